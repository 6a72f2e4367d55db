"""A second compensator on the domain (issue 16 item 6): detected, and it cannot stall the cell.

Two compensators answer every step on /controller/reference_trajectory. The controller takes
the first valid reference of a step (a different second one is a 'conflict', kept only as a
fallback; one after the step was computed is 'stale') and reports 'second_publisher' in its
/diagnostics, which no longer says 'ok'. It is *not* refused: rclpy's Python callbacks carry
no publisher identity, so the cell follows whichever answers a step first. Even two identical
compensators drift apart (measured: from step 42 of 400): in lockstep the plant moves on once
the first answer is in, the slower one is then late for that step, skips it and pauses its
learning.
"""

import numpy as np
from outage import counters, recorded_steps, statuses, step_of, TORQUE_LIMIT
from processes import node_args, recorder_args
import pytest

from nnref.analysis.integrity import void_reason
from nnref.analysis.reader import read_bag

DURATION = 2.0
STEPS = 400


def _run(procs, tmp_path, second):
    bag_path = tmp_path / 'two_compensators.mcap'
    procs.start('recorder', recorder_args(bag_path))
    for key in ('controller', 'trajectory', 'compensator'):
        procs.start(key, node_args(key, 'compensated'))
    procs.start('compensator_b', node_args('compensator', 'compensated', *second))
    procs.start('plant', node_args('plant', 'compensated', '-p', f'duration:={DURATION}',
                                   recorded=True, subscribers=('compensator',)))
    cell = ('recorder', 'controller', 'trajectory', 'compensator', 'compensator_b')
    procs.wait_for('plant', 'finished', 120, also_alive=cell)
    assert procs.wait('plant', 30) == 0
    for key in cell:
        assert procs.stop(key) == 0, procs.log(key)
        assert 'Traceback' not in procs.log(key)
    bag = read_bag(str(bag_path))
    assert not bag.truncated
    assert recorded_steps(bag, '/controller/joint_command') == list(range(STEPS))
    final = statuses(bag, 'controller')[-1][1]
    return bag, final


@pytest.mark.timeout(200)
def test_an_identical_second_compensator_is_reported_and_cannot_stall(procs, tmp_path):
    """Same configuration: reported, every step commanded, torques bounded, learning on."""
    bag, final = _run(procs, tmp_path, ())
    assert 'second_publisher' in final.message and final.level >= 1, final.message
    assert void_reason(bag.messages['/diagnostics']) == ''  # not on a plant topic: not void
    tau = np.array([m.effort for _, m in bag.messages['/controller/joint_command']])
    assert np.all(np.isfinite(tau)) and np.all(np.abs(tau) <= TORQUE_LIMIT)
    force = np.array([m.wrench.force.x for _, m in bag.messages['/ft_sensor/wrench']])
    assert force.max() < 100.0  # below the protective stop


@pytest.mark.timeout(200)
def test_a_different_second_compensator_is_reported_and_cannot_stall(procs, tmp_path):
    """A pass-through second compensator: its late answers rejected, every step commanded.

    Which of the two references of a step comes first is the race of the two processes: the
    cell is steered by the faster one (there is no publisher identity in rclpy's Python
    callbacks to refuse the other); the fault says so.
    """
    bag, final = _run(procs, tmp_path, ('-p', "mode:='off'"))
    assert 'second_publisher' in final.message and final.level >= 1, final.message
    # The slower compensator's answers: after the step was computed ('stale') or beside the
    # first one ('conflict').
    rejected = counters(final)
    assert sum(int(rejected.get(f'references_rejected_{r}', 0))
               for r in ('stale', 'conflict')) > 0, rejected
    tau = np.array([m.effort for _, m in bag.messages['/controller/joint_command']])
    assert np.all(np.isfinite(tau)) and np.all(np.abs(tau) <= TORQUE_LIMIT)


@pytest.mark.timeout(200)
def test_a_second_plant_mid_run_is_rejected_and_the_run_equals_the_core(procs, tmp_path):
    """Issue 16 item 8: a second plant starts at t = 1 s of an 8 s run and publishes step 0.

    Its /joint_states go backward from the graph's sequence ('backward', not a restart: the
    first plant's samples never stopped), its wrenches are for steps already answered; the
    first plant's run completes and equals the core run; 'second_publisher' (ERROR) is
    reported.
    """
    from nnref.core.scenarios import scenario
    from nnref.core.simulation import simulate

    duration, steps = 8.0, 1600
    bag_path = tmp_path / 'two_plants.mcap'
    procs.start('recorder', recorder_args(bag_path))
    cell = ('recorder', 'controller', 'trajectory', 'compensator')
    for key in cell[1:]:
        procs.start(key, node_args(key, 'compensated'))
    procs.start('plant', node_args('plant', 'compensated', '-p', f'duration:={duration}',
                                   recorded=True))
    procs.wait_for('plant', 'sim time 1.00 s', 120, also_alive=cell)
    procs.start('plant_b', node_args('plant', 'compensated', '-p', 'duration:=30.0',
                                     '-p', "lockstep.subscribers:=['controller']",
                                     '-p', 'lockstep.resend_timeout:=0.5',
                                     '-p', 'start_delay:=0.0'))
    procs.wait_for('plant_b', 'starting:', 60, also_alive=cell + ('plant',))
    assert 'finished' not in procs.log('plant'), 'the run ended before the second plant began'
    procs.wait_for('plant', 'finished', 120, also_alive=cell)
    assert procs.wait('plant', 30) == 0
    for key in cell + ('plant_b',):
        assert procs.stop(key) == 0, procs.log(key)
        assert 'Traceback' not in procs.log(key)
    bag = read_bag(str(bag_path))
    assert recorded_steps(bag, '/controller/joint_command') == list(range(steps))
    final = statuses(bag, 'controller')[-1][1]
    rejected = counters(final)
    assert int(rejected.get('joint_states_rejected_backward', 0)) >= 1, rejected
    # The nodes' 'second_publisher' faults make the analysis call the run void (issue 19).
    assert void_reason(bag.messages['/diagnostics']).startswith(
        'a second publisher on /clock, /ft_sensor/wrench, /joint_states during the run')
    core = simulate(scenario('compensated'), duration)
    tau = {}
    for _, m in bag.messages['/controller/joint_command']:
        tau.setdefault(step_of(m), tuple(m.effort))
    assert np.max(np.abs(np.array([tau[k] for k in range(steps)]) - core.tau)) <= 1e-9
