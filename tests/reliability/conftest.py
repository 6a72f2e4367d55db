"""Fixtures of the reliability tests."""

from processes import Processes
import pytest


@pytest.fixture
def procs(tmp_path):
    """Yield a Processes whose logs go to tmp_path; every process is killed afterwards."""
    p = Processes(str(tmp_path))
    try:
        yield p
    finally:
        p.close()
