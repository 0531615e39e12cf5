"""Output files: checked before any work starts, then written atomically.

`check_output_file` and `check_output_dir` refuse, with one line naming the flag and the path,
a place an output cannot go (a folder where a file goes, a path under a file, a folder that
cannot be written), so that a command stops before its work, not after it.

A write is a temporary file in the same folder, then a rename: a reader never sees half a
file, and a write that fails (or is killed) leaves the old file, or none, in place.
"""

import contextlib
import os
import tempfile
from pathlib import Path


class OutputPathError(ValueError):
    """An output path that cannot be written."""


def check_output_file(path, flag: str) -> Path:
    """Refuses a file output that is a folder, lies under a file or cannot be written."""
    path = Path(path)
    if path.is_dir():
        raise OutputPathError(f"{flag} {path}: is a folder; expected a file to write")
    if path.exists() and not os.access(path, os.W_OK):
        raise OutputPathError(f"{flag} {path}: cannot be written (permission denied)")
    _check_can_create_in(path.parent, flag, path)
    return path


def check_output_dir(path, flag: str) -> Path:
    """Refuses a folder output that is a file, lies under a file or cannot be written in."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise OutputPathError(f"{flag} {path}: is a file; expected a folder")
    _check_can_create_in(path, flag, path)
    return path


def _check_can_create_in(folder: Path, flag, path):
    """The nearest folder of `folder` that exists must be one, and one we can create in."""
    for ancestor in (folder, *folder.parents):
        if not ancestor.exists():
            continue
        if not ancestor.is_dir():
            raise OutputPathError(f"{flag} {path}: {ancestor} is a file, not a folder")
        try:  # the only sure test, for any user (root included) and any file system
            with tempfile.TemporaryFile(dir=ancestor):
                pass
        except OSError as e:
            raise OutputPathError(f"{flag} {path}: cannot write in {ancestor} "
                                  f"({e.strerror.lower()})") from None
        return


@contextlib.contextmanager
def atomic_output(path):
    """A binary file to write; it replaces `path` only when the block ends without error."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    handle, temporary = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(handle, "wb") as f:
            yield f
            f.flush()
            os.fsync(f.fileno())
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(temporary, 0o666 & ~umask)  # mkstemp makes it private; outputs are not
        os.replace(temporary, path)
    except BaseException:
        if os.path.exists(temporary):
            os.unlink(temporary)
        raise


def write_atomically(path, text: str) -> None:
    with atomic_output(path) as f:
        f.write(text.encode("utf-8"))
