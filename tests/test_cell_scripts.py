"""scripts/cell.sh (the sealed side) and scripts/compensator.sh (in front of it) work apart."""

import os
import re
import signal
import subprocess
import time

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


def _children(pgid, name):
    """Return the pids of the processes of process group ``pgid`` that run node ``name``."""
    found = []
    for entry in os.listdir('/proc'):
        if not entry.isdigit():
            continue
        try:
            if os.getpgid(int(entry)) != pgid:
                continue
            with open(f'/proc/{entry}/cmdline', 'rb') as f:
                words = f.read().split(b'\0')
        except (OSError, ProcessLookupError):
            continue
        if any(word.endswith(f'/lib/nnref/{name}'.encode()) for word in words):
            found.append(int(entry))
    return found


@pytest.mark.slow
@pytest.mark.timeout(200)
def test_a_node_that_dies_stops_the_cell_with_one_line(tmp_path):
    """SIGKILL of the controller mid-run (lockstep): cell.sh stops everything, one error line.

    A stopped node is waited for (the lockstep run rides it out); a dead one is not.
    """
    logs = tmp_path / 'logs'
    cell = subprocess.Popen(['bash', str(ROOT / 'scripts' / 'cell.sh'), '--scenario', 'nominal',
                             '--direct', '--duration', '60', '--logs', str(logs)], cwd=ROOT,
                            stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=dict(os.environ),
                            start_new_session=True)
    try:
        deadline = time.monotonic() + 120
        while 'sim time 1.00 s' not in _read(logs / 'plant.log'):
            assert time.monotonic() < deadline and cell.poll() is None, _read(logs / 'plant.log')
            time.sleep(0.1)
        controllers = _children(cell.pid, 'controller')
        assert len(controllers) == 1, controllers
        os.kill(controllers[0], signal.SIGKILL)
        out, err = cell.communicate(timeout=60)
    finally:
        if cell.poll() is None:
            os.killpg(cell.pid, signal.SIGKILL)
            cell.wait(timeout=10)
    assert cell.returncode == 1, out + err
    # bash itself reports a background job ended by a signal ('line N: PID Killed ...').
    lines = [line for line in err.strip().splitlines()
             if not re.search(r'line \d+: +\d+ Killed', line)]
    assert len(lines) == 1, err
    assert lines[0].startswith('[cell] error: controller died: killed by signal 9'), err
    assert not _children(cell.pid, 'plant'), 'the plant was left running'
    print(lines[0])


def _read(path):
    try:
        return path.read_text()
    except FileNotFoundError:
        return ''
