"""Writing the files a user asked for (logs, reports, recordings, exports) so that nothing else is
written: never through a symlink planted at the name (another user's, in a shared folder), never
over a file by a predictable temporary name. A report or an export is written whole under a
private temporary name (mkstemp: O_EXCL, random) in the target's folder and renamed onto the
target, which replaces a symlink there rather than following it; a log, written as the run goes
(so that a killed run leaves it readable), is opened with O_NOFOLLOW.
"""
from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from pathlib import Path

from .errors import UserError


def _refuse_symlink(path: Path) -> None:
    if path.is_symlink():
        raise UserError("a symlink is at this output's name: mocosim writes no file through a link it did not "
                        "make (remove it, or choose another name)", file=str(path))


@contextlib.contextmanager
def private_temp(path: Path, suffix: str = ".part"):
    """A new temporary file beside `path` (a random name, created exclusively), yielded as its Path
    and renamed onto `path` when the block ends without an error; removed otherwise."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=suffix, dir=path.parent)
    os.close(fd)
    try:
        yield Path(tmp)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def write_new(path: Path, data: str | bytes) -> None:
    """Write a report or a file of an export whole or not at all, never through a symlink."""
    with private_temp(Path(path)) as tmp:
        if isinstance(data, str):
            tmp.write_text(data)
        else:
            tmp.write_bytes(data)


def copy_new(src: Path, path: Path) -> None:
    """Copy a file (an FMU into an export) as `write_new` writes one."""
    with private_temp(Path(path)) as tmp:
        shutil.copyfile(src, tmp)


def open_log(path: Path, exclusive: bool = False):
    """The run's log file, opened for writing without following a symlink at its name (UserError:
    one is there); `exclusive`: refused when any file is there (a replay's log never replaces one)."""
    path = Path(path)
    _refuse_symlink(path)
    flags = os.O_WRONLY | os.O_CREAT | os.O_TRUNC | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_CLOEXEC", 0)
    if exclusive:
        flags |= os.O_EXCL
    try:
        fd = os.open(path, flags, 0o666)
    except FileExistsError:
        raise UserError("a file is already at this log's name", file=str(path)) from None
    except OSError as exc:
        if exc.errno in (getattr(os, "ELOOP", -1),):
            raise UserError("a symlink is at this log's name: mocosim writes no file through it", file=str(path)) from None
        raise
    return os.fdopen(fd, "wb")
