"""Files the FMU builders write into the cache."""
from __future__ import annotations

import os


def readable_as_umask_allows(path) -> None:
    """Give a file made by mkstemp (mode 0600) the mode the user's umask gives a new file, so
    other tools (and users) can read the cached FMUs."""
    mask = os.umask(0)
    os.umask(mask)
    os.chmod(path, 0o666 & ~mask)
