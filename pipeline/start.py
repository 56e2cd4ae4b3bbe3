"""The `mocosim` program's first module: it imports nothing but the standard library, so that a
process that cannot load the rest (out of memory, a broken install) ends with one line and exit 1,
not a traceback."""
from __future__ import annotations

import os
import sys


def entry():
    """Load the command line (pipeline/cli.py) and run it."""
    try:
        from .cli import entry as run
    except MemoryError:
        sys.stderr.write("error: out of memory while starting\n")
        sys.stderr.flush()
        os._exit(1)
    except ImportError as exc:
        sys.stderr.write(f"error: cannot start: {exc} (out of memory, or an incomplete install: `make install` "
                         "installs everything)\n")
        sys.stderr.flush()
        os._exit(1)
    run()
