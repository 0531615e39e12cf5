"""The `grasp` command's start (grasp.launch): the variables it adds, a user's own kept, and
the one start again that sets glibc's tunables, seen from inside both interpreters."""

import os
import platform
import subprocess
import sys

import pytest

from grasp import launch


def test_the_variables_added_on_glibc_and_elsewhere():
    assert launch.missing_variables({}, "glibc") == {
        "OPENBLAS_NUM_THREADS": "1", "GLIBC_TUNABLES": "glibc.malloc.tcache_count=200"}
    # Not glibc: its tunables mean nothing there.
    assert launch.missing_variables({}, "") == {"OPENBLAS_NUM_THREADS": "1"}


def test_a_users_own_settings_are_kept():
    # Set, even empty (glibc's defaults asked for), is the user's.
    assert launch.missing_variables({"GLIBC_TUNABLES": ""}, "glibc") == {
        "OPENBLAS_NUM_THREADS": "1"}
    assert launch.missing_variables({"GLIBC_TUNABLES": "glibc.malloc.tcache_count=7",
                                     "OPENBLAS_NUM_THREADS": "4"}, "glibc") == {}


def test_this_machine_reports_its_c_library():
    # Against the standard library's own reading of the interpreter's binary.
    assert (launch.libc_name() == "glibc") == (platform.libc_ver()[0] == "glibc")


def test_main_starts_again_once_with_the_tunables(monkeypatch):
    started = []

    class Started(Exception):
        pass

    def execv(path, argv):
        started.append((path, argv, os.environ.get("GLIBC_TUNABLES"),
                        os.environ.get("OPENBLAS_NUM_THREADS")))
        raise Started

    monkeypatch.setattr(launch, "libc_name", lambda: "glibc")
    monkeypatch.setattr(os, "execv", execv)
    monkeypatch.delenv("GLIBC_TUNABLES", raising=False)
    monkeypatch.delenv("OPENBLAS_NUM_THREADS", raising=False)
    monkeypatch.setattr(sys, "argv", ["grasp", "eval", "--policy", "rules"])
    with pytest.raises(Started):
        launch.main()
    assert started == [(sys.executable, [sys.executable, "-m", "grasp", "eval", "--policy",
                                         "rules"], launch.GLIBC_TUNABLES, "1")]


def test_main_runs_the_command_where_nothing_is_missing(monkeypatch):
    import grasp.cli

    monkeypatch.setattr(os, "execv", lambda *a: pytest.fail("started again"))
    monkeypatch.setenv("GLIBC_TUNABLES", "")
    monkeypatch.setenv("OPENBLAS_NUM_THREADS", "2")
    monkeypatch.setattr(grasp.cli, "main", lambda: 7)
    with pytest.raises(SystemExit) as done:
        launch.main()
    assert done.value.code == 7
    assert os.environ["OPENBLAS_NUM_THREADS"] == "2"


@pytest.mark.skipif(launch.libc_name() != "glibc", reason="glibc's tunables")
def test_the_command_runs_again_in_the_same_process_with_the_tunables(tmp_path):
    # Each interpreter that starts writes its process id and the two variables as it sees them.
    (tmp_path / "sitecustomize.py").write_text(
        "import os\n"
        f"with open({str(tmp_path / 'starts.txt')!r}, 'a') as f:\n"
        "    f.write(f\"{os.getpid()} {os.environ.get('GLIBC_TUNABLES')} "
        "{os.environ.get('OPENBLAS_NUM_THREADS')}\\n\")\n")
    environment = {k: v for k, v in os.environ.items()
                   if k not in ("GLIBC_TUNABLES", "OPENBLAS_NUM_THREADS")}
    environment["PYTHONPATH"] = os.pathsep.join(
        [str(tmp_path)] + [p for p in environment.get("PYTHONPATH", "").split(os.pathsep) if p])
    done = subprocess.run([sys.executable, "-c", "import sys; sys.argv = ['grasp', '--help']; "
                           "from grasp.launch import main; main()"],
                          env=environment, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith("usage: grasp ")
    first, second = (line.split() for line in
                     (tmp_path / "starts.txt").read_text().splitlines())
    assert first[1:] == ["None", "None"]
    assert second == [first[0], launch.GLIBC_TUNABLES, "1"]  # the same process, started again
