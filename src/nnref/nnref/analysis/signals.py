"""Time series of one run, taken from the decoded messages of a bag.

Times are the messages' header stamps (sim time) in seconds. When the earliest stamp is below
1e5 s (a sim clock that starts at zero) the time axis is used as is, otherwise it is shifted so
that the earliest stamp is t = 0.
"""

import dataclasses

import numpy as np

from nnref.analysis.kinematics import LINK_LENGTHS, tool_position
from nnref.lockstep import topics

SIM_TIME_LIMIT_S = 1e5


@dataclasses.dataclass
class Series:
    """Samples of one or more quantities on a common time axis [s]."""

    t: np.ndarray
    values: dict

    def __getitem__(self, name):
        """Return the samples of a quantity."""
        return self.values[name]

    def __len__(self):
        """Return the number of samples."""
        return len(self.t)


@dataclasses.dataclass
class RunSignals:
    """Series of one run; a series is None when the bag lacks its topic."""

    force: Series
    """fx: force the tool exerts on the wall [N] (/ft_sensor/wrench)."""
    target: Series = None
    """fd: desired force [N] (/controller/target_wrench)."""
    tool: Series = None
    """x, y: tool position [m] from /joint_states by forward kinematics."""
    desired: Series = None
    """x, y: raw task (/desired_trajectory)."""
    reference: Series = None
    """x, y: reference the controller follows (/controller/reference_trajectory)."""
    correction: Series = None
    """phi_f, phi_p: NN corrections (/compensator/correction)."""
    time_origin: float = 0.0


def _stamp(msg, log_time_ns):
    stamp = msg.header.stamp
    return stamp.sec + stamp.nanosec * 1e-9


def _times(entries):
    return np.array([_stamp(msg, log) for log, msg in entries], dtype=float)


def _trajectory_series(entries):
    rows = [(_stamp(msg, log), msg.points[0].transforms[0].translation)
            for log, msg in entries if msg.points and msg.points[0].transforms]
    if not rows:
        return None
    return Series(np.array([r[0] for r in rows]), {
        'x': np.array([r[1].x for r in rows]), 'y': np.array([r[1].y for r in rows])})


def _joint_angles(msg):
    names = list(msg.name)
    return tuple(msg.position[names.index(name)] for name in topics.JOINT_NAMES)


def extract_signals(bag, link_lengths=LINK_LENGTHS):
    """Build the run's series from a read Bag (see nnref.analysis.reader.read_bag).

    The bag's messages must be those the graph used (``nnref.analysis.selection``): one
    sample per step, joint states with the plant's joint names.
    """
    from nnref.analysis.reader import BagError

    messages = bag.messages
    wrenches = messages.get(topics.WRENCH, [])
    if not wrenches:
        note = f'; {bag.truncation_note()}' if bag.truncated else ''
        raise BagError(f'{bag.path}: no messages on {topics.WRENCH} (needed for the force '
                       f'metrics){note}')
    run = RunSignals(force=Series(_times(wrenches), {
        'fx': np.array([msg.wrench.force.x for _, msg in wrenches])}))
    targets = messages.get(topics.TARGET_WRENCH, [])
    if targets:
        run.target = Series(_times(targets), {
            'fd': np.array([msg.wrench.force.x for _, msg in targets])})
    joints = messages.get(topics.JOINT_STATES, [])
    if joints:
        q = np.array([_joint_angles(msg) for _, msg in joints])
        x, y = tool_position(q, link_lengths)
        run.tool = Series(_times(joints), {'x': x, 'y': y, 'q1': q[:, 0], 'q2': q[:, 1]})
    run.desired = _trajectory_series(messages.get(topics.DESIRED_TRAJECTORY, []))
    run.reference = _trajectory_series(messages.get(topics.REFERENCE_TRAJECTORY, []))
    if run.desired is None:
        # Without a compensator the task's trajectory is remapped onto the controller's
        # reference topic: the reference is the task.
        run.desired = run.reference
    corrections = messages.get(topics.CORRECTION, [])
    if corrections:
        run.correction = Series(_times(corrections), {
            'phi_f': np.array([msg.vector.x for _, msg in corrections]),
            'phi_p': np.array([msg.vector.y for _, msg in corrections])})
    series = [s for s in (run.force, run.target, run.tool, run.desired, run.reference,
                          run.correction) if s is not None and len(s)]
    earliest = min(float(s.t.min()) for s in series)
    if earliest >= SIM_TIME_LIMIT_S:
        run.time_origin = earliest
        for s in series:
            s.t = s.t - earliest
    return run


def signals_from_simulation(result, with_correction):
    """Build RunSignals from a core SimulationResult (the series a lockstep bag would hold).

    A lockstep run of the graph equals the core simulation, so this gives the bag's metrics
    without running the graph (used to check the published results).
    """
    t = result.t
    run = RunSignals(force=Series(t, {'fx': result.force[:, 0]}),
                     target=Series(t, {'fd': result.desired_force}))
    x, y = tool_position(result.q, LINK_LENGTHS)
    run.tool = Series(t, {'x': x, 'y': y, 'q1': result.q[:, 0], 'q2': result.q[:, 1]})
    run.desired = Series(t, {'x': result.desired[:, 0], 'y': result.desired[:, 1]})
    run.reference = Series(t, {'x': result.reference[:, 0], 'y': result.reference[:, 1]})
    if with_correction:
        run.correction = Series(t, {'phi_f': result.phi[:, 1], 'phi_p': result.phi[:, 0]})
    return run
