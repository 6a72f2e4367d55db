"""Two graphs on one machine never mix (issue 19, item 1), from separate processes.

Before: two `scripts/demo.sh --scenario compensated --duration 2` started together with the
default environment answered each other's plants (torques off the core in 186-400 of 400
steps, by up to 25.7 N m), every node logged 'second_publisher', and both demos exited 0
with tables from the corrupted bags. Now the demo takes a free ROS domain of its own when
none is set, refuses a given one where an nnref node runs (or that another run of this
machine reserved), the cell and the compensator refuse to start a node that already runs on
their domain, and a run during which a second publisher appeared on a plant topic is void:
its table says so and the demo exits 1. Timing-dependent: each two-demo test runs twice.
"""

import os
import re
import signal
import subprocess

import numpy as np
from processes import node_args
import pytest

from nnref.analysis.reader import read_bag
from nnref.core.scenarios import scenario
from nnref.core.simulation import simulate
from nnref.nodes.interface.messages import StepClock

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), '..', '..'))
SCRIPTS = os.path.join(ROOT, 'scripts')
STEPS = StepClock(0.005)


def _script(name, *args, env=None):
    return subprocess.Popen(['bash', os.path.join(SCRIPTS, name), *map(str, args)], cwd=ROOT,
                            stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True,
                            env=env or dict(os.environ))


def _finish(*procs, timeout=400):
    """Wait for every process; return [(status, stdout, stderr)] (kill what is left)."""
    done = []
    try:
        for proc in procs:
            out, err = proc.communicate(timeout=timeout)
            done.append((proc.returncode, out, err))
    finally:
        for proc in procs:
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait(timeout=10)
    return done


def _equals_core(bag_path, duration):
    """Assert the bag's commands and forces are the clean core run's (<= 1e-9), every step."""
    bag = read_bag(str(bag_path))
    core = simulate(scenario('compensated'), duration)
    tau = {STEPS.index(m.header.stamp): tuple(m.effort)
           for _, m in bag.messages['/controller/joint_command']}
    force = {STEPS.index(m.header.stamp): m.wrench.force.x
             for _, m in bag.messages['/ft_sensor/wrench']}
    steps = len(core.t)
    assert sorted(tau) == list(range(steps)) and sorted(force) == list(range(steps))
    assert np.max(np.abs(np.array([tau[k] for k in range(steps)]) - core.tau)) <= 1e-9
    assert np.max(np.abs(np.array([force[k] for k in range(steps)]) - core.force[:, 0])) <= 1e-9


def _one_error_line(err):
    lines = err.strip().splitlines()
    assert len(lines) == 1 and 'Traceback' not in err, err
    return lines[0]


@pytest.mark.slow
@pytest.mark.timeout(600)
@pytest.mark.parametrize('attempt', [1, 2])
def test_two_demos_started_together_take_domains_of_their_own(tmp_path, attempt):
    """No ROS_DOMAIN_ID: each demo picks a free domain; both runs equal the core exactly."""
    env = {k: v for k, v in os.environ.items() if k != 'ROS_DOMAIN_ID'}
    demos = [_script('demo.sh', '--scenario', 'compensated', '--duration', '2', '--output',
                     tmp_path / name, env=env) for name in ('a', 'b')]
    results = _finish(*demos)
    domains = []
    for (status, out, err), name in zip(results, ('a', 'b')):
        domains.append(re.search(r'on ROS domain (\d+) \(free', out).group(1))
        assert status == 0, (domains, out[-2000:] + err[-2000:])
        assert 'second_publisher' not in err and 'VOID' not in out, out + err
        _equals_core(tmp_path / name / 'compensated.mcap', 2.0)
        assert 'VOID' not in (tmp_path / name / 'results.md').read_text()
    assert domains[0] != domains[1], domains


@pytest.mark.slow
@pytest.mark.timeout(600)
@pytest.mark.parametrize('attempt', [1, 2])
def test_two_demos_given_one_domain_never_run_together(tmp_path, attempt):
    """One ROS_DOMAIN_ID for both: one runs (= core), the other refuses with one line."""
    domain = os.environ['ROS_DOMAIN_ID']
    demos = [_script('demo.sh', '--scenario', 'compensated', '--duration', '2', '--output',
                     tmp_path / name) for name in ('a', 'b')]
    results = _finish(*demos)
    assert sorted(status for status, _, _ in results) == [0, 2], results
    for (status, out, err), name in zip(results, ('a', 'b')):
        if status == 0:
            _equals_core(tmp_path / name / 'compensated.mcap', 2.0)
        else:
            assert _one_error_line(err) == (
                f'[demo] error: ROS domain {domain} is taken by another nnref run on this '
                'machine (unset ROS_DOMAIN_ID to get a free one)')
            assert not (tmp_path / name).exists()  # nothing written


@pytest.mark.slow
@pytest.mark.timeout(400)
@pytest.mark.parametrize('attempt', [1, 2])
def test_a_second_plant_during_a_demo_makes_the_run_void(procs, tmp_path, attempt):
    """A plant from another process joins the demo's domain mid-run: exit 1, the table: void.

    It is a foreign node (started past the scripts' checks, as another user's graph would
    be); the demo's own run still completes (the nodes reject the foreign samples), but it
    cannot be told apart from a mixed one: its results are void.
    """
    env = dict(os.environ, ROS_DOMAIN_ID=str(procs.domain_id))
    out_dir = tmp_path / 'out'
    demo = _script('demo.sh', '--scenario', 'compensated', '--duration', '6', '--output',
                   out_dir, env=env)
    try:
        procs.wait_for_file(out_dir / 'logs' / 'compensated' / 'plant.log', 'sim time 1.00 s',
                            200)
        procs.start('plant_b', node_args('plant', 'compensated', '-p', 'duration:=60.0',
                                         '-p', "lockstep.subscribers:=['controller']",
                                         '-p', 'lockstep.resend_timeout:=0.5',
                                         '-p', 'start_delay:=0.0'))
        procs.wait_for('plant_b', 'starting:', 60)
    finally:
        ((status, out, err),) = _finish(demo)
    assert 'finished' not in procs.log('plant_b')
    assert status == 1, out[-2000:] + err[-2000:]
    bag = out_dir / 'compensated.mcap'
    errors = [line for line in err.splitlines() if line.startswith('[demo] error:')]
    assert errors[0].startswith(f"[demo] error: 'compensated': {bag}: void: a second "
                                'publisher on '), errors
    assert '/joint_states' in errors[0] and errors[-1].startswith('[demo] error: void runs'), \
        errors
    assert 'Traceback' not in out + err
    table = (out_dir / 'results.md').read_text().splitlines()
    assert table[2].startswith('| run | **VOID (a second publisher on '), table[:3]
    assert re.search(r'^run +VOID \(a second publisher', out, re.MULTILINE), out


@pytest.mark.timeout(240)
def test_scripts_refuse_a_domain_where_their_nodes_run(procs, tmp_path):
    """A compensator and a plant run on the domain: each script refuses, one line, exit 2."""
    domain = procs.domain_id
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
    procs.start('compensator', node_args('compensator', 'compensated'))
    procs.start('plant', node_args('plant', 'uncertain', '-p',
                                   "lockstep.subscribers:=['nobody']"))  # waits, never steps
    for key in ('compensator', 'plant'):
        procs.wait_for(key, 'lockstep timing', 60)
    cases = (('compensator.sh', (), {'compensator'}),
             ('cell.sh', ('--duration', '1', '--record', tmp_path / 'cell.mcap'), {'plant'}),
             ('demo.sh', ('--scenario', 'nominal', '--output', tmp_path / 'demo'),
              {'plant', 'compensator'}))  # the demo: any nnref node (those seen first)
    for script, args, names in cases:
        ((status, _, err),) = _finish(_script(script, *args, env=env), timeout=120)
        assert status == 2, (script, err)
        line = _one_error_line(err)
        found = re.fullmatch(
            rf'\[{script[:-3]}\] error: (.+) already running on ROS domain {domain}: a second '
            r'graph there would answer its plant \(stop it, or use another ROS_DOMAIN_ID\)',
            line)
        assert found and set(found.group(1).split(', ')) <= names, line
    assert not (tmp_path / 'cell.mcap').exists() and not (tmp_path / 'demo').exists()
    for key in ('compensator', 'plant'):  # they were left alone
        assert procs.procs[key].poll() is None
        assert procs.stop(key) == 0
    # A compensator killed (its participant still known for a while) does not block its
    # restart: only nodes heard on /diagnostics count.
    procs.start('killed', node_args('compensator', 'compensated'))
    procs.wait_for('killed', 'lockstep timing', 60)
    procs.signal('killed', signal.SIGKILL)
    procs.wait('killed', 10)
    again = _script('compensator.sh', env=env)
    try:
        line = again.stderr.readline()
        while 'lockstep timing' not in line:
            assert line, _finish(again)
            line = again.stderr.readline()
    finally:
        again.send_signal(signal.SIGINT)
        ((status, _, err),) = _finish(again, timeout=60)
    assert status == 0, err
