"""Fixtures of the process-level fault tests."""

from processes import Processes
import pytest


@pytest.fixture
def procs(tmp_path):
    """Yield a Processes (logs in tmp_path, its own ROS domain); kill what is left after."""
    p = Processes(str(tmp_path))
    try:
        yield p
    finally:
        p.close()
