"""Closed-loop simulation of plant + task + (compensator) + sealed controller.

This is the ground truth that the ROS node graph must reproduce in lockstep. One control step
k at t_k = k * period runs in exactly the order the graph does:

1. the plant reports its measurement at t_k;
2. the task gives the raw desired reference and F_d at t_k;
3. the compensator (if any) learns from the measurement and rewrites the reference;
4. the controller's supervisor validates the (rewritten) reference (``ReferenceGuard``) and
   computes tau_k from the measurement and the reference it chose (hold on a miss, protective
   stop on excessive force), exactly as the controller node does;
5. the plant integrates tau_k over [t_k, t_{k+1}].

With a reference latency of d > 0 steps (``Scenario.latency``) the reference produced in step
3 reaches the controller d steps later: the reference used at step k was computed from the
measurement and the task point of step k - d, and the controller takes the newest reference
that has arrived (as in real-time mode, where the compensator answers a joint state after the
controller has already used it).

Two paths compute a run (``simulate(path=...)``): the objects above, step by step in Python
(``ClosedLoop``: the reference, what the ROS nodes run), and the fast path, the same kernels
compiled into one closed loop by numba (``nnref.core.fused``; docs/benchmarks.md). They give
the same result (tests/core/test_core_fused.py).
"""

from collections import deque
from dataclasses import dataclass, field, fields
from importlib.util import find_spec
from typing import Optional

import numpy as np

from nnref.core.compensator import ReferenceCompensator, TRIPS
from nnref.core.controller import ImpedanceController
from nnref.core.laws.registry import LAWS
from nnref.core.plant import diverged, Plant
from nnref.core.protective_stop import stop_reason
from nnref.core.reference_guard import REJECTION_REASONS
from nnref.core.signals import reference_tuple, ReferencePoint
from nnref.core.supervisor import ControllerSupervisor
from nnref.core.trajectory import TaskTrajectory

PATHS = ('auto', 'fused', 'python')
"""How ``simulate`` runs: 'fused' (the compiled closed loop), 'python' (the objects), 'auto'
(fused when it can: ``fused_unavailable``)."""


@dataclass
class RunOutcome:
    """What happened in a closed-loop run besides its time series (times in s of sim time).

    divergence_trips: times at which the compensator's divergence guard tripped;
    divergence_reason: the guard's reason ('' when it never tripped);
    stopped_at, stop_reason: when and why the protective stop latched (None, '' if never);
    rejections: references rejected by the controller's guard, by reason;
    references_held: control steps that used a held reference; reference_lost_events: times
    'reference lost' latched; corrections_clamped, correction_rate_clamped: the compensator's
    envelope; torque_saturations: steps with a saturated torque;
    first_contact: first time the true contact force exceeded the controller's contact
    threshold (None: never); contact_losses: drops of the true contact force back below the
    threshold after that; max_health, final_health: the law's health measure (``Law.health``:
    a network's weight norm; largest, sampled every ``HEALTH_EVERY`` steps, and at the end; 0
    without compensator).
    """

    divergence_trips: list = field(default_factory=list)
    divergence_reason: str = ''
    stopped_at: Optional[float] = None
    stop_reason: str = ''
    rejections: dict = field(default_factory=dict)
    references_held: int = 0
    reference_lost_events: int = 0
    corrections_clamped: int = 0
    correction_rate_clamped: int = 0
    torque_saturations: int = 0
    first_contact: Optional[float] = None
    contact_losses: int = 0
    max_health: float = 0.0
    final_health: float = 0.0


HEALTH_EVERY = 10


@dataclass
class SimulationResult:
    """Time series of a closed-loop run, one row per control step k (arrays, SI units).

    t (N,), q (N, 2), qd (N, 2), force (N, 2) the sensor's F_e, tool (N, 2) true tool position,
    desired (N, 6) raw task reference [x, y, vx, vy, ax, ay], reference (N, 6) the reference
    published for step k (the compensator's output, or the task; what the reference topic
    carries; the controller may reject or delay it), desired_force (N,), tau (N, 2) commanded
    torque, phi (N, 2) [phi_p, phi_f], contact (N,) the controller's contact decision;
    true_force (N, 2) the noise-free contact force and outcome (``RunOutcome``), where known
    (a recorded graph run has neither).
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    force: np.ndarray
    tool: np.ndarray
    desired: np.ndarray
    reference: np.ndarray
    desired_force: np.ndarray
    tau: np.ndarray
    phi: np.ndarray
    contact: np.ndarray
    true_force: Optional[np.ndarray] = None
    outcome: Optional[RunOutcome] = None
    path: str = ''
    """How the run was computed: 'fused' or 'python' (``simulate``; '' for a graph run)."""

    WIDTHS = {'t': 1, 'q': 2, 'qd': 2, 'force': 2, 'tool': 2, 'desired': 6, 'reference': 6,
              'desired_force': 1, 'tau': 2, 'phi': 2, 'contact': 1, 'true_force': 2}
    """Columns per series in a row of ``from_rows``."""

    @classmethod
    def from_rows(cls, rows, names, **extra):
        """Build a result from rows that hold the series ``names`` in order, flattened."""
        a = np.array(rows, dtype=float).reshape(len(rows), -1)
        series, column = {}, 0
        for name in names:
            width = cls.WIDTHS[name]
            series[name] = a[:, column] if width == 1 else a[:, column:column + width]
            column += width
        series['contact'] = series['contact'].astype(bool)
        return cls(**series, **extra)


SERIES = tuple(f.name for f in fields(SimulationResult) if f.name not in ('outcome', 'path'))


class ClosedLoop:
    """The objects of one scenario wired in the lockstep order above."""

    def __init__(self, scenario, reference_fault=None):
        """Instantiate plant, task, controller and (optional) compensator of ``scenario``.

        reference_fault: optional fault injection ``f(k, reference)`` returning what reaches
        the controller at step k: a ReferencePoint, None (nothing arrives) or a
        (frame_id, ReferencePoint) pair.
        """
        self.scenario = scenario
        self.plant = Plant(scenario.plant)
        self.task = TaskTrajectory(scenario.task)
        self.controller = ImpedanceController(scenario.controller)
        self.supervisor = ControllerSupervisor(scenario.controller, self.controller,
                                               latest=scenario.latency > 0)
        self.compensator = (ReferenceCompensator(scenario.compensator)
                            if scenario.compensator is not None else None)
        self.reference_fault = reference_fault
        self.published = None  # the reference produced in the last step
        self._in_flight = deque()  # (step, reference) produced, not yet at the controller

    def step(self):
        """Run one control step; return (measurement, desired, reference, F_d, tau).

        reference is the one the controller used (the held one on a miss).
        """
        m = self.plant.measure()
        k = self.plant.step_index
        desired = self.task.sample(m.t)
        f_d = self.task.desired_force(m.t)
        reference = (self.compensator.step(m, desired, f_d)
                     if self.compensator is not None else desired)
        self.published = reference
        stamp = k
        if self.scenario.latency:
            self._in_flight.append((k, reference))
            stamp, reference = (self._in_flight.popleft()
                                if len(self._in_flight) > self.scenario.latency else (k, None))
        sent = reference
        if reference is not None and self.reference_fault is not None:
            sent = self.reference_fault(stamp, reference)
        if sent is not None:
            frame, point = sent if isinstance(sent, tuple) else ('base_link', sent)
            self.supervisor.offer(stamp, frame, point, k_now=k, k_done=k - 1)
        tau = self.supervisor.step(k, m.q, m.qd, m.force, f_d)
        if tau is None:  # nothing valid ever arrived: the node would not command either
            tau = (0.0, 0.0)
        used = self.supervisor.reference
        self.plant.step(tau)
        return m, desired, used if used is not None else ReferencePoint(0.0, 0.0), f_d, tau


def fused_unavailable(scenario):
    """Return why ``scenario`` cannot run on the fused path, or None when it can."""
    comp = scenario.compensator
    if comp is not None:
        if LAWS[comp.method].KERNEL is None:
            return f'the law {comp.method!r} has no kernel (laws.base: KERNEL)'
        if comp.envelope.fallback == 'last_good':
            return "the envelope's fallback 'last_good' restores saved states (object path)"
    if find_spec('numba') is None:
        return 'numba is not installed'
    return None


def prepare_fused(scenarios):
    """Compile (or load from the cache) the fused loop of every law of ``scenarios``.

    Run once before starting worker processes, so that they load the cache instead of each
    compiling the same loops. Returns the number of loops, 0 where numba is missing.
    """
    ready = set()
    for sc in scenarios:
        method = sc.compensator.method if sc.compensator else ''
        if method in ready or fused_unavailable(sc) is not None:
            continue
        try:
            simulate(sc, sc.plant.period, path='fused')
        except (ArithmeticError, ValueError):
            continue  # a scenario that cannot run: its own run reports why; try another
        ready.add(method)
    return len(ready)


def simulate(scenario, duration=5.0, path='auto'):
    """Run ``scenario`` for ``duration`` seconds of sim time and return a SimulationResult.

    path: 'auto' (the fused path when ``fused_unavailable`` finds nothing against it, else the
    objects), 'fused' (ValueError saying why when it cannot) or 'python'; the result's
    ``path`` says which ran.
    """
    if path not in PATHS:
        raise ValueError(f'path must be one of {PATHS}, got {path!r}')
    why = fused_unavailable(scenario) if path != 'python' else 'python requested'
    if path == 'fused' and why is not None:
        raise ValueError(f'no fused path for this scenario: {why}')
    n = int(round(duration / scenario.plant.period))
    loop = ClosedLoop(scenario)
    if why is None:
        rows, outcome = _run_fused(loop, n)
    else:
        rows, outcome = _run_objects(loop, n)
    result = SimulationResult.from_rows(rows, SERIES, outcome=outcome,
                                        path='fused' if why is None else 'python')
    _contacts(result, scenario.controller.contact_threshold)
    return result


def _run_objects(loop, n):
    """Run the objects of ``loop`` for n steps; return (rows, outcome without contacts)."""
    kinematics = loop.plant.arm.kinematics
    outcome = RunOutcome()
    trips = 0
    rows = []
    for k in range(n):
        true_force = loop.plant.true_contact_force()
        m, desired, _, f_d, tau = loop.step()
        reference = loop.published
        x, y = kinematics(m.q[0], m.q[1])[:2]
        phi = (0.0, 0.0)
        if loop.compensator is not None:
            phi = loop.compensator.phi
            if loop.compensator.guard.trip_count != trips:
                trips = loop.compensator.guard.trip_count
                outcome.divergence_trips.append(m.t)
            if k % HEALTH_EVERY == 0:
                health = loop.compensator.health()
                if health > outcome.max_health:
                    outcome.max_health = health
        rows.append((m.t, *m.q, *m.qd, *m.force, x, y, *reference_tuple(desired),
                     *reference_tuple(reference), f_d, *tau, *phi,
                     float(loop.controller.in_contact), *true_force))
    _summarize(loop, outcome)
    return rows, outcome


def _contacts(result, threshold):
    """Set the outcome's first contact and contact losses from the true contact force."""
    touching = result.true_force[:, 0] > threshold
    if touching.any():
        result.outcome.first_contact = float(result.t[np.argmax(touching)])
    result.outcome.contact_losses = int(np.count_nonzero(touching[:-1] & ~touching[1:]))


def _summarize(loop, outcome):
    """Copy the counters of the loop's safety objects into ``outcome``."""
    sup, period = loop.supervisor, loop.scenario.plant.period
    if sup.stop.latched:
        outcome.stopped_at, outcome.stop_reason = sup.stop.latch_step * period, sup.stop.reason
    outcome.rejections = dict(sup.guard.rejections)
    outcome.references_held = sup.guard.held
    outcome.reference_lost_events = sup.guard.lost_events
    outcome.torque_saturations = sup.counters['torque_saturations']
    comp = loop.compensator
    if comp is not None:
        outcome.divergence_reason = comp.guard.reason
        outcome.corrections_clamped = comp.envelope.clamped
        outcome.correction_rate_clamped = comp.envelope.rate_clamped
        outcome.final_health = comp.health()
        if outcome.final_health > outcome.max_health:
            outcome.max_health = outcome.final_health


def _run_fused(loop, n):
    """Run ``loop``'s scenario for n steps on the fused path; return (rows, outcome)."""
    from nnref.core import fused  # numba: imported only here
    sc, plant, sup = loop.scenario, loop.plant, loop.supervisor
    period = sc.plant.period
    sensor = sc.plant.sensor
    noise = (plant._rng.normal(0.0, sensor.force_noise_std, (n, 2))
             if sensor.force_noise_std > 0.0 else np.zeros((n, 2)))
    comp = loop.compensator
    if comp is not None:
        method, c = comp.config.method, comp.config
        law_p, law_st = comp.law.kernel_data()
        e = c.envelope
        env = (*e.max_correction, *e.max_rate, float(e.saturation_window),
               1.0 if e.fallback == 'relearn' else 0.0, float(e.max_relearns),
               float(e.relearn_scale), float(e.relearn_delay), float(e.max_health),
               float(e.saturation_limit))
        comp_p = (*comp.params, c.mode != 'off')
        velocity = comp.law.velocity_channel
    else:
        method, law_p, law_st, env = '', (0.0,), (np.zeros(1),), (0.0, 0.0, 0.0, 0.0, 1.0) + (
            0.0,) * 6
        comp_p, velocity = (0.4, 0.4, 0.0, period, False, False), True
    rows = np.empty((n, fused.COLUMNS))
    counters = np.zeros(fused.N_COUNTERS)
    counters[fused.C_DIVERGED_STEP] = -1.0
    trip_times = np.zeros(n)
    safety = sc.controller.safety
    n_trips = fused.for_method(method)(
        n, period, plant.model, plant._h, plant._substeps, plant.state, plant._sensor,
        noise, loop.task.params, comp is not None, comp_p, velocity, env, law_p, law_st,
        sup.guard.params, sup.guard.latest, safety.reference.frame_id == 'base_link',
        sc.latency, float(safety.max_desired_force), loop.controller.params, sup.stop.params,
        HEALTH_EVERY, rows, counters, trip_times)
    if counters[fused.C_DIVERGED_STEP] >= 0:
        raise ValueError(diverged(counters[fused.C_DIVERGED_STEP] * period))
    outcome = RunOutcome(
        divergence_trips=[float(t) for t in trip_times[:n_trips]],
        rejections={reason: int(counters[fused.C_REJECTIONS + i])
                    for i, reason in enumerate(REJECTION_REASONS)
                    if counters[fused.C_REJECTIONS + i]},
        references_held=int(counters[fused.C_HELD]),
        reference_lost_events=int(counters[fused.C_LOST_EVENTS]),
        torque_saturations=int(counters[fused.C_SATURATIONS]))
    if counters[fused.C_STOP_STEPS]:
        outcome.stopped_at = int(counters[fused.C_LATCH_STEP]) * period
        outcome.stop_reason = stop_reason(safety.stop, counters[fused.C_FORCE_OK] != 0.0,
                                          counters[fused.C_MAGNITUDE], counters[fused.C_SPEED])
    if comp is not None:
        if n_trips:
            outcome.divergence_reason = TRIPS[int(counters[fused.C_TRIP_REASON])]
        outcome.corrections_clamped = int(counters[fused.C_CLAMPED])
        outcome.correction_rate_clamped = int(counters[fused.C_RATE_CLAMPED])
        outcome.max_health = float(counters[fused.C_MAX_HEALTH])
        outcome.final_health = float(counters[fused.C_FINAL_HEALTH])
        if outcome.final_health > outcome.max_health:
            outcome.max_health = outcome.final_health
    return rows, outcome
