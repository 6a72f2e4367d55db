"""scripts/cell.sh (the sealed side) and scripts/compensator.sh (in front of it) work apart."""

import subprocess

import pytest
from script_helpers import cell_with_compensator, ROOT

from nnref.analysis.reader import read_bag


@pytest.mark.slow
@pytest.mark.timeout(200)
def test_compensator_script_in_front_of_the_cell(tmp_path):
    """The cell waits for the compensator, runs 1 s in lockstep, and both stop cleanly."""
    bag = tmp_path / 'cell.mcap'
    cell_out, _ = cell_with_compensator(['--duration', '1.0', '--record', str(bag)],
                                        ['--save', str(tmp_path / 'w.json')])
    assert 'finished 200 steps' in cell_out
    assert (tmp_path / 'w.json').stat().st_size > 100
    messages = read_bag(str(bag)).messages
    # Every step is there; a step re-published after a slow start may appear twice.
    for topic in ('/compensator/correction', '/controller/joint_command'):
        stamps = {(m.header.stamp.sec, m.header.stamp.nanosec) for _, m in messages[topic]}
        assert len(stamps) == 200, topic


def test_scripts_reject_bad_options():
    """One clear line and exit 2 for a bad option."""
    for script, args in (('cell.sh', ['--scenario', 'compensated']),
                         ('compensator.sh', ['--mode', 'wild']),
                         ('compensator.sh', ['--load', '/nonexistent.json'])):
        result = subprocess.run(['bash', str(ROOT / 'scripts' / script), *args],
                                stdin=subprocess.DEVNULL, capture_output=True, text=True,
                                timeout=60)
        assert result.returncode == 2, result.stderr
        assert len(result.stderr.strip().splitlines()) == 1, result.stderr
