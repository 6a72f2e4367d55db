"""What a bag must show after the compensator was away (test helper, shared by the fault tests).

Used by the one-host SIGKILL test (test_process_faults.py) and the two-host tests
(test_two_hosts.py): the same fault must give the same behaviour wherever the compensator runs.
"""

import numpy as np

from nnref.core.controller import ControllerConfig
from nnref.core.protective_stop import ProtectiveStopConfig
from nnref.core.reference_guard import ReferenceGuardConfig
from nnref.nodes.interface.messages import StepClock

STEPS = StepClock(0.005)
N_MISSED = ReferenceGuardConfig().max_missed_steps
FORCE_LIMIT = ProtectiveStopConfig().force_limit
TORQUE_LIMIT = ControllerConfig().torque_limit


def step_of(msg):
    """Return the control step of a stamped message."""
    return STEPS.index(msg.header.stamp)


def statuses(bag, name):
    """Return [(step, status)] of node ``name`` in the bag's /diagnostics."""
    return [(step_of(m), s) for _, m in bag.messages.get('/diagnostics', [])
            for s in m.status if s.name == name]


def counters(status):
    """Return the key/values of a DiagnosticStatus as a dict of strings."""
    return {kv.key: kv.value for kv in status.values}


def recorded_steps(bag, topic):
    """Return the sorted distinct steps of ``topic`` in the bag (a re-published step once)."""
    return sorted({step_of(m) for _, m in bag.messages.get(topic, [])})


def check_resumed(bag, after):
    """Assert that compensation resumed after step ``after`` and 'reference_lost' cleared."""
    phi = [m.vector for _, m in bag.messages['/compensator/correction'] if step_of(m) > after]
    assert any(abs(v.x) > 1e-4 or abs(v.y) > 1e-4 for v in phi)
    assert 'reference_lost' not in statuses(bag, 'controller')[-1][1].message


def restart_unrecorded(bag):
    """Return True when the bag holds no correction of the restarted compensator.

    The recorder did not match the new compensator's publishers for the rest of the run
    (its corrections stop where the killed one's did), while the controller did.
    """
    phi_steps = recorded_steps(bag, '/compensator/correction')
    return phi_steps == list(range(phi_steps[0], phi_steps[-1] + 1)) and (
        'reference_lost' not in statuses(bag, 'controller')[-1][1].message)


def check_compensator_outage(bag, n, max_first_step, restart_recorded=True):
    """Assert what a run of n steps with the compensator gone for a while recorded.

    The controller held the last reference, latched 'reference_lost' at most N_MISSED steps
    after the last reference, kept pressing on the wall without a spike; the recorder kept
    recording every step; the restarted compensator resumed and the fault cleared.
    max_first_step: the first recorded command may be this late (a recorder matched after the
    plant started). restart_recorded False: the bag lacks the restarted compensator's
    corrections (``restart_unrecorded``); everything else is asserted, its resumption on the
    controller's status alone. Returns a one-line summary of what was measured.
    """
    assert not bag.truncated
    commands = bag.messages['/controller/joint_command']
    # Every step commanded and recorded, through the fault.
    steps = recorded_steps(bag, '/controller/joint_command')
    assert steps[0] <= max_first_step and steps == list(range(steps[0], n))
    tau = np.array([m.effort for _, m in commands])
    assert np.all(np.isfinite(tau)) and np.all(np.abs(tau) <= TORQUE_LIMIT)
    force = {step_of(m): m.wrench.force.x for _, m in bag.messages['/ft_sensor/wrench']}
    assert sorted(force)[-1] == n - 1 and max(force.values()) < FORCE_LIMIT
    phi_steps = recorded_steps(bag, '/compensator/correction')
    gap = [k for a, b in zip(phi_steps, phi_steps[1:]) for k in range(a + 1, b)]
    if restart_recorded:
        assert phi_steps[-1] == n - 1 and len(gap) > N_MISSED
    else:
        gap = list(range(phi_steps[-1] + 1, n))
    assert phi_steps[0] <= max_first_step
    last_before = gap[0] - 1
    final = counters(statuses(bag, 'controller')[-1][1])
    assert int(final['reference_lost_events']) == 1
    # The controller's own count of held steps is the outage (the recorder may match the
    # restarted compensator's publisher later than the controller does; the first fresh
    # references may still be rejected as too far from the held tool: 'offset').
    held = int(final['references_held'])
    assert held > N_MISSED
    first_after = last_before + held + 1
    # Still pressing on the wall, without a spike, while nobody compensates.
    during = [force[k] for k in range(last_before + 1, first_after)]
    assert min(during) > 5.0 and max(during) < FORCE_LIMIT
    # The fault is in the bag, stamped with the step it latched: N misses after the last one.
    lost = [(k, s) for k, s in statuses(bag, 'controller') if 'reference_lost' in s.message]
    assert lost and lost[0][0] - last_before <= N_MISSED
    assert lost[0][1].level == 2  # ERROR
    # Restarted: compensation resumes (phi moves again) and the fault is cleared.
    if restart_recorded:
        check_resumed(bag, first_after + 10)
    else:
        assert 'reference_lost' not in statuses(bag, 'controller')[-1][1].message
    return (f'compensator away for {held} steps (k = {last_before + 1}..{first_after - 1}), '
            f'reference_lost at k = {lost[0][0]} ({lost[0][0] - last_before} steps after the '
            f'last reference), force during the outage {min(during):.1f}..{max(during):.1f} N, '
            f'max force {max(force.values()):.1f} N, {len(commands)} commands, '
            f'{sum(len(v) for v in bag.messages.values())} messages in the bag')
