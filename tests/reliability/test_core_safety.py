"""ROS-free safety logic: reference watchdog and validation, protective stop, envelope, guard."""

from dataclasses import replace
import math

from hypothesis import given, HealthCheck, settings
from hypothesis import strategies as st
import numpy as np

from nnref.core.compensator import CompensatorConfig, ReferenceCompensator
from nnref.core.controller import ControllerConfig, ImpedanceController
from nnref.core.envelope import EnvelopeConfig
from nnref.core.network import NetworkConfig, weight_norm
from nnref.core.protective_stop import ProtectiveStopConfig
from nnref.core.reference_guard import ReferenceGuard, ReferenceGuardConfig
from nnref.core.scenarios import scenario
from nnref.core.signals import ReferencePoint
from nnref.core.simulation import ClosedLoop, simulate
from nnref.core.supervisor import ControllerSupervisor, SafetyConfig

LIMIT = ControllerConfig().torque_limit
FORCE_LIMIT = ProtectiveStopConfig().force_limit
P = ReferencePoint(0.5, 0.0)


def _run(loop, n):
    rows = []
    for _ in range(n):
        m, _, reference, _, tau = loop.step()
        rows.append((m.force[0], m.force[1], *tau, reference.y))
    return np.array(rows)


def test_defaults_leave_every_scenario_unchanged():
    """The supervisor with default limits never rejects, holds, clamps or stops."""
    for name in ('nominal', 'uncertain', 'compensated'):
        loop = ClosedLoop(scenario(name))
        _run(loop, 1000)
        sup = loop.supervisor
        assert sup.guard.rejections == {} and sup.guard.held == 0 and not sup.stop.latched
        if loop.compensator is not None:
            env = loop.compensator.envelope
            assert env.clamped == env.rate_clamped == 0 and not loop.compensator.guard.tripped


class _Killed:
    """A compensator that is dead (does not run, publishes nothing) for steps [start, end)."""

    def __init__(self, compensator, start, end):
        self.compensator, self.start, self.end, self.k = compensator, start, end, -1

    def dead(self, k):
        return self.start <= k < self.end

    def step(self, m, raw, f_d):
        self.k += 1
        return raw if self.dead(self.k) else self.compensator.step(m, raw, f_d)

    @property
    def phi(self):
        return self.compensator.phi


def _killed_run(start, end, n):
    loop = ClosedLoop(scenario('compensated'))
    killed = loop.compensator = _Killed(loop.compensator, start, end)
    loop.reference_fault = lambda k, r: None if killed.dead(k) else r
    rows, events = [], {}
    for k in range(n):
        m, _, _, _, tau = loop.step()
        rows.append((m.force[0], *tau))
        for event in loop.supervisor.events:
            events.setdefault(event, k)
    return loop, np.array(rows), events


def test_watchdog_holds_latches_lost_and_recovers():
    """Compensator dead for 1 s: hold, 'lost' after exactly N misses, recover at once."""
    n_missed = ReferenceGuardConfig().max_missed_steps
    loop, a, events = _killed_run(300, 500, 1000)
    assert events['lost'] == 300 + n_missed - 1 and events['recovered'] == 500
    # The resumed references are followed once they come within max_offset of the tool.
    rejected = loop.supervisor.guard.rejections
    assert set(rejected) <= {'offset'} and rejected.get('offset', 0) < 50
    assert loop.supervisor.guard.held == 200 + rejected.get('offset', 0)
    assert np.all(np.isfinite(a[:, 1:])) and np.all(np.abs(a[:, 1:]) <= LIMIT)
    # Force regulation continues on the held reference: still in contact, no spike.
    assert a[300:500, 0].min() > 5.0 and a[:, 0].max() < FORCE_LIMIT
    clean = simulate(scenario('compensated'), 5.0)
    assert abs(np.mean(a[900:1000, 0]) - np.mean(clean.force[900:1000, 0])) < 1.0


def test_references_lost_on_the_wire_while_the_network_winds_up():
    """References dropped while the compensator keeps learning blind: still safe."""
    loop = ClosedLoop(scenario('compensated'),
                      reference_fault=lambda k, r: None if 300 <= k < 500 else r)
    a = _run(loop, 1000)
    assert np.all(np.isfinite(a[:, 2:4])) and np.all(np.abs(a[:, 2:4]) <= LIMIT)
    assert a[:, 0].max() < FORCE_LIMIT
    assert loop.compensator.envelope.clamped > 0  # the envelope bounded the wind-up


def test_latch_recovery_keeps_holding():
    """Recovery 'latch': after 'reference lost' fresh references are not followed again."""
    config = replace(scenario('uncertain'), controller=ControllerConfig(
        model=scenario('uncertain').controller.model, safety=SafetyConfig(
            reference=ReferenceGuardConfig(recovery='latch'))))
    loop = ClosedLoop(config, reference_fault=lambda k, r: None if 100 <= k < 120 else r)
    ys = _run(loop, 300)[:, 4]
    assert loop.supervisor.guard.lost
    assert np.all(ys[100:] == ys[100])


def _guard():
    return ReferenceGuard(ReferenceGuardConfig())


def test_rejections_are_counted_by_reason():
    """Frame, non-finite, workspace, limits, rate, stale, conflict, future, out of order."""
    g = _guard()
    assert g.offer(0, 'base_link', P, k_now=0) is None
    assert g.select(0) == P
    cases = [
        (1, 'tool0', P, 'frame'),
        (1, 'base_link', replace(P, y=math.nan), 'non_finite'),
        (1, 'base_link', replace(P, vx=math.inf), 'non_finite'),
        (1, 'base_link', ReferencePoint(0.9, 0.0), 'workspace'),
        (1, 'base_link', ReferencePoint(0.0, 0.01), 'workspace'),
        (1, 'base_link', replace(P, vy=50.0), 'limits'),
        (1, 'base_link', replace(P, ay=1e4), 'limits'),
        (1, 'base_link', replace(P, y=0.2), 'rate'),
        (0, 'base_link', replace(P, y=0.001), 'stale'),
        (500, 'base_link', P, 'future'),
    ]
    for k, frame, point, reason in cases:
        assert g.offer(k, frame, point, k_now=1, k_done=0) == reason, (k, point)
    assert g.offer(1, 'base_link', replace(P, y=0.01), k_now=1, k_done=0) is None
    assert g.offer(1, 'base_link', replace(P, y=0.02), k_now=1, k_done=0) == 'conflict'
    assert g.select(1).y == 0.01
    # The rate allowance grows with the steps since the last valid reference.
    assert g.offer(5, 'base_link', replace(P, y=0.2), k_now=5, k_done=4) is None
    assert g.rejections == {'frame': 1, 'non_finite': 2, 'workspace': 2, 'limits': 2,
                            'rate': 1, 'stale': 1, 'future': 1, 'conflict': 1}
    realtime = ReferenceGuard(ReferenceGuardConfig(), latest=True)
    assert realtime.offer(3, 'base_link', P, k_now=3) is None
    assert realtime.offer(2, 'base_link', P, k_now=3) == 'out_of_order'
    assert realtime.offer(4, 'base_link', P, k_now=40) == 'stale'


def test_hostile_references_in_the_closed_loop():
    """Every 3rd reference is NaN, a 0.3 m jump, in tool0 or outside the box: all rejected."""
    def hostile(k, r):
        kind = k % 12
        if kind == 0:
            return replace(r, x=math.nan)
        if kind == 3:
            return replace(r, y=r.y + 0.3)
        if kind == 6:
            return ('tool0', r)
        if kind == 9:
            return replace(r, x=5.0)
        return r
    loop = ClosedLoop(scenario('compensated'), reference_fault=hostile)
    a = _run(loop, 1000)
    rej = loop.supervisor.guard.rejections
    assert rej == {'non_finite': 84, 'rate': 84, 'frame': 83, 'workspace': 83}
    assert loop.supervisor.guard.held == sum(rej.values()) - 1  # step 0: nothing to hold yet
    assert np.all(np.isfinite(a[:, 2:4])) and np.all(np.abs(a[:, 2:4]) <= LIMIT)
    assert a[:, 0].max() < FORCE_LIMIT and not loop.supervisor.guard.lost
    clean = simulate(scenario('compensated'), 5.0)
    assert np.max(np.abs(a[100:, 4] - clean.reference[100:1000, 1])) < 0.03


def _stop_scenario(limit):
    base = scenario('nominal')
    return replace(base, controller=ControllerConfig(
        safety=SafetyConfig(stop=ProtectiveStopConfig(force_limit=limit))))


def test_protective_stop_latches_holds_and_releases_the_force():
    """Nominal impact peaks at ~45 N: a 30 N limit latches on that step, then the force drops."""
    loop = ClosedLoop(_stop_scenario(30.0))
    a = _run(loop, 600)
    stop = loop.supervisor.stop
    k = stop.latch_step
    assert stop.latched and a[k, 0] > 30.0 and np.all(a[:k, 0] <= 30.0)
    assert a[k:, 0].max() < a[k, 0] + 5.0  # at most one more step of rise
    assert a[k + 100:, 0].max() < 1.0  # retreated off the wall within 0.5 s
    assert np.all(np.isfinite(a[:, 2:4])) and np.all(np.abs(a[:, 2:4]) <= LIMIT)
    assert loop.supervisor.counters['protective_stop_steps'] == 600 - k


def test_non_finite_force_and_bad_targets():
    """A NaN force reading stops; NaN / negative / huge targets are rejected and held."""
    config = ControllerConfig()
    sup = ControllerSupervisor(config, ImpedanceController(config))
    q, qd = (-0.5, 2.0), (0.0, 0.0)
    sup.offer(0, 'base_link', ReferencePoint(0.45, 0.1), k_now=0)
    assert sup.step(0, q, qd, (0.0, 0.0), math.nan) is None  # no valid target yet
    sup.offer(1, 'base_link', ReferencePoint(0.45, 0.1), k_now=1)
    assert sup.step(1, q, qd, (0.0, 0.0), 20.0) is not None
    for k, target in enumerate((-1.0, 1e6, math.inf), start=2):
        sup.offer(k, 'base_link', ReferencePoint(0.45, 0.1), k_now=k)
        sup.step(k, q, qd, (0.0, 0.0), target)
        assert sup.last_target == 20.0
    assert sup.counters['targets_rejected'] == 4
    tau = sup.step(9, q, qd, (math.nan, 0.0), 20.0)
    assert sup.stop.latched and 'stopped' in sup.events and tau == (0.0, 0.0)


_number = st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                    st.floats(-2.0, 2.0), st.sampled_from([0.0, 1e300, -1e300, 5e-324]))


def test_singular_and_overflowing_states_do_not_crash():
    """q2 = 0 (stretched arm: singular Jacobian) and q1 + q2 overflowing: no exception."""
    config = ControllerConfig()
    sup = ControllerSupervisor(config, ImpedanceController(config))
    for k, q in enumerate(((0.0, 0.0), (1e308, 1.7e308))):
        sup.offer(k, 'base_link', ReferencePoint(0.79, 0.0), k_now=k)
        tau = sup.step(k, q, (0.0, 0.0), (0.0, 0.0), 20.0)
        assert all(math.isfinite(t) and abs(t) <= 200.0 for t in tau)
    assert tau == (0.0, 0.0) and sup.counters['compute_errors'] >= 1


@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(refs=st.lists(st.tuples(st.integers(-3, 40), st.sampled_from(['base_link', 'tool0', '']),
                               st.tuples(*[_number] * 6)), min_size=1, max_size=30),
       state=st.tuples(*[_number] * 6), target=_number)
def test_fuzz_supervisor_never_commands_non_finite_or_unsaturated_torque(refs, state, target):
    """Random and extreme references, states and targets: tau finite and |tau| <= limit."""
    config = ControllerConfig(model=scenario('uncertain').controller.model)
    sup = ControllerSupervisor(config, ImpedanceController(config))
    sup.offer(0, 'base_link', ReferencePoint(0.48, 0.0), k_now=0)
    for k, (step, frame, values) in enumerate(refs):
        sup.offer(step, frame, ReferencePoint(*values), k_now=k, k_done=k - 1)
        tau = sup.step(k, state[:2], state[2:4], state[4:6], target)
        if tau is None:
            continue
        assert all(math.isfinite(t) for t in tau)
        assert all(abs(t) <= lim for t, lim in zip(tau, config.torque_limit))


def _measurement_stream():
    loop = ClosedLoop(scenario('uncertain'))
    for _ in range(400):
        m, desired, _, f_d, _ = loop.step()
        yield m, desired, f_d


def test_envelope_clamps_magnitude_and_rate():
    """A tight envelope bounds |phi| and its per-step change, and counts the clamps."""
    env = EnvelopeConfig(max_correction=(0.002, 0.01), max_rate=(1e-4, 1e-3))
    comp = ReferenceCompensator(CompensatorConfig(envelope=env))
    phis = []
    for m, desired, f_d in _measurement_stream():
        comp.step(m, desired, f_d)
        phis.append(comp.phi)
    phis = np.array(phis)
    assert np.all(np.abs(phis) <= np.array(env.max_correction))
    assert np.all(np.abs(np.diff(phis, axis=0)) <= np.array(env.max_rate) + 1e-15)
    assert comp.envelope.clamped > 0 and comp.envelope.rate_clamped > 0


def test_divergence_guard_freezes_and_falls_back():
    """A huge learning rate blows the weights up: trip, freeze (last good) or pass through."""
    for fallback in ('last_good', 'pass_through'):
        config = CompensatorConfig(method='paper',
                                   network=NetworkConfig(learning_rates=(50.0, 50.0)),
                                   envelope=EnvelopeConfig(fallback=fallback))
        comp = ReferenceCompensator(config)
        tripped_at = None
        for k, (m, desired, f_d) in enumerate(_measurement_stream()):
            out = comp.step(m, desired, f_d)
            assert all(math.isfinite(v) for v in (out.x, out.y, out.vx, *comp.phi))
            if comp.guard.tripped and tripped_at is None:
                tripped_at, frozen = k, comp.network.weights()
        assert tripped_at is not None and comp.guard.trip_count == 1
        assert comp.network.weights() == frozen  # learning frozen
        if fallback == 'last_good':
            assert comp.guard.healthy(weight_norm(*frozen))  # ... at the last good weights
        if fallback == 'pass_through':
            assert comp.phi == (0.0, 0.0) and out == desired


def test_realtime_late_cycles_reuse_the_last_reference_then_hold():
    """Real time: reuse_steps late cycles reuse the reference as published, then it is held.

    Lockstep never reuses: a missing reference of a step is held at once.
    """
    moving = ReferencePoint(0.5, 0.01, vx=0.0, vy=0.12, ax=0.0, ay=-0.3)
    g = ReferenceGuard(ReferenceGuardConfig(reuse_steps=2, max_missed_steps=5), latest=True)
    assert g.offer(0, 'base_link', moving, k_now=0) is None
    assert g.select(0) == moving
    assert g.select(1) == moving and g.select(2) == moving  # one and two cycles late
    held = g.select(3)
    assert (held.x, held.y, held.vy, held.ay) == (0.5, 0.01, 0.0, 0.0)
    assert g.reused == 2 and g.held == 1 and g.missed == 3 and not g.lost
    g.select(4)
    g.select(5)
    assert g.lost and g.held == 3  # the watchdog counts reused cycles as misses
    # Once lost, the old reference is never reused: held until a fresh one recovers it.
    assert g.offer(6, 'base_link', moving, k_now=6) is None
    assert g.select(6) == moving and not g.lost
    lockstep = ReferenceGuard(ReferenceGuardConfig(reuse_steps=2))
    assert lockstep.offer(0, 'base_link', moving, k_now=0, k_done=None) is None
    assert lockstep.select(0) == moving
    assert lockstep.select(1).vy == 0.0 and lockstep.reused == 0 and lockstep.held == 1
