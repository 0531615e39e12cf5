"""How the `grasp` command starts: in the process environment its plant steps fastest in.

Two settings, each measured on the box's scripted grasp (README, "Speed"; `grasp bench`
measures the pair against neither in every run, `launch_speedup`), neither changing a result:

- glibc's allocator keeps more freed blocks at hand (`glibc.malloc.tcache_count=200`, from
  its default of 7 per size and thread). Drake's discrete contact solver allocates and frees
  many small blocks at every plant step: profiled (`perf`, the plant alone), a fifth of its
  time went to malloc and free.
- OpenBLAS (numpy's and scipy's) runs one thread (`OPENBLAS_NUM_THREADS=1`). Its matrices
  here are small, the work is spread over processes, and its idle threads were seen spinning
  beside the plant.

glibc reads its tunables only when a process starts, so the command starts itself once more
with them set, before it has imported anything heavy; worker processes inherit both (a fork
keeps the allocator as it is; a spawned process reads the environment). A variable the user
set is left as it is (`GLIBC_TUNABLES= grasp ...` runs on glibc's defaults), and a C library
other than glibc gets only the second. A script that imports grasp as a library runs in
whatever environment its own process started with.
"""

import os
import sys

GLIBC_TUNABLES = "glibc.malloc.tcache_count=200"
LAUNCH_VARIABLES = ("GLIBC_TUNABLES", "OPENBLAS_NUM_THREADS")


def libc_name() -> str:
    """'glibc' on a glibc system, '' elsewhere (musl, macOS, Windows)."""
    try:
        return os.confstr("CS_GNU_LIBC_VERSION").split()[0]
    except (AttributeError, ValueError, OSError, IndexError):
        return ""


def launch_environment(libc: str) -> dict:
    """The variables the command runs with on this C library."""
    wanted = {"OPENBLAS_NUM_THREADS": "1"}
    if libc == "glibc":
        wanted["GLIBC_TUNABLES"] = GLIBC_TUNABLES
    return wanted


def missing_variables(environ, libc: str) -> dict:
    """The launch environment's variables `environ` does not set (a user's own stay)."""
    return {k: v for k, v in launch_environment(libc).items() if k not in environ}


def process_environment(environ=os.environ) -> dict:
    """The launch variables as this process has them (None: unset): what a timing ran in."""
    return {k: environ.get(k) for k in LAUNCH_VARIABLES}


def main():
    missing = missing_variables(os.environ, libc_name())
    os.environ.update(missing)  # OpenBLAS reads its own when numpy loads it, after this
    if "GLIBC_TUNABLES" in missing:
        try:
            os.execv(sys.executable, [sys.executable, "-m", "grasp", *sys.argv[1:]])
        except OSError:
            pass  # cannot start again (no interpreter at that path): run on glibc's defaults
    from grasp.cli import main as command
    sys.exit(command())
