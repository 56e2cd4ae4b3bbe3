import os
import sys
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))  # the test units (tests/units.py) must import inside FMU hosts


@pytest.fixture(scope="session")
def cache(tmp_path_factory):
    """A session-wide FMU cache (builds are content-addressed, so sharing is safe)."""
    path = Path(os.environ.get("MOCOSIM_TEST_CACHE", tmp_path_factory.mktemp("fmu-cache")))
    return path
