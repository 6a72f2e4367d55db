"""The whole graph in one process on one executor (``ros2 run nnref graph``).

Same nodes, same topics as the multi-process graph; used by the tests and by users who want
a quick, deterministic run. A probe node records what crosses the topics.
"""

import argparse
from dataclasses import dataclass
import signal
import sys
import time

from geometry_msgs.msg import Vector3Stamped, WrenchStamped
import numpy as np
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import MultiDOFJointTrajectory

from nnref.core.model import TwoLinkArm
from nnref.core.scenarios import CELLS, SCENARIO_NAMES
from nnref.core.simulation import reference_array, SimulationResult
from nnref.nodes.compensator_node import CompensatorNode
from nnref.nodes.controller_node import ControllerNode
from nnref.nodes.interface import (
    CORRECTION,
    DESIRED_TRAJECTORY,
    JOINT_COMMAND,
    JOINT_STATES,
    reference_from_msg,
    REFERENCE_TRAJECTORY,
    STEP_QOS,
    StepClock,
    TARGET_WRENCH,
    WRENCH,
)
from nnref.nodes.param_files import load_param_files, node_param_files, overrides_for
from nnref.nodes.parameters import ConfigurationError
from nnref.nodes.plant_node import PlantNode
from nnref.nodes.trajectory_node import TrajectoryNode

EXECUTORS = {'events': EventsExecutor, 'single': SingleThreadedExecutor}
REMAP_TO_CONTROLLER = ['--ros-args', '-r', f'{DESIRED_TRAJECTORY}:={REFERENCE_TRAJECTORY}']
REQUIRED = (JOINT_STATES, WRENCH, REFERENCE_TRAJECTORY, TARGET_WRENCH, JOINT_COMMAND)


class Probe(Node):
    """Stores every message of the interface topics by step index."""

    def __init__(self, period, **kwargs):
        """Subscribe to the interface topics."""
        super().__init__('graph_probe', **kwargs)
        self.steps = StepClock(period)
        self.rows = {}
        for topic, kind in ((JOINT_STATES, JointState), (WRENCH, WrenchStamped),
                            (DESIRED_TRAJECTORY, MultiDOFJointTrajectory),
                            (REFERENCE_TRAJECTORY, MultiDOFJointTrajectory),
                            (TARGET_WRENCH, WrenchStamped), (JOINT_COMMAND, JointState),
                            (CORRECTION, Vector3Stamped)):
            self.create_subscription(kind, topic, self._store(topic), STEP_QOS)

    def _store(self, topic):
        def callback(msg):
            self.rows.setdefault(self.steps.index(msg.header.stamp), {})[topic] = msg
        return callback


@dataclass
class GraphRun:
    """A finished in-process run: the series seen on the topics and the wall time."""

    result: SimulationResult
    wall_time: float
    steps: int
    counters: dict
    sim_time: float


def run_graph(scenario='compensated', duration=5.0, param_files=None, executor='events',
              compensator=None, overrides=None, timeout=120.0, domain_id=None, record=True):
    """Run the graph of ``scenario`` in-process for ``duration`` sim seconds.

    compensator: None = run it when the scenario has one (compensated); True/False forces it.
    overrides: {node: {param: value}} applied after the files. record: False runs the graph
    without the probe (for timing the nodes alone); the GraphRun's result is then None.
    Returns a GraphRun; raises TimeoutError if the run does not finish within ``timeout`` wall
    seconds.
    """
    def merged_for(name):
        files = param_files if param_files is not None else node_param_files(name, scenario)
        return load_param_files(files)
    extra = {n: dict(v) for n, v in (overrides or {}).items()}
    use_compensator = scenario in CELLS if compensator is None else compensator
    if duration is not None:
        extra.setdefault('plant', {}).setdefault('duration', float(duration))
    extra.setdefault('plant', {})
    extra['plant'].setdefault('lockstep.wait_for_subscribers',
                              2 + int(use_compensator) + int(record))
    context = Context()
    # No rclpy signal handlers: they would not stop this loop; Ctrl-C raises
    # KeyboardInterrupt in the caller's thread as usual (and main() maps SIGTERM to it).
    rclpy.init(context=context, domain_id=domain_id,
               signal_handler_options=SignalHandlerOptions.NO)
    nodes = []
    try:
        def make(cls, name, cli_args=()):
            node = cls(context=context, cli_args=list(cli_args), use_global_arguments=False,
                       parameter_overrides=overrides_for(name, merged_for(name),
                                                         extra.get(name)))
            nodes.append(node)
            return node

        plant = make(PlantNode, 'plant')
        # Without a compensator the task's trajectory is the controller's reference.
        make(TrajectoryNode, 'trajectory', [] if use_compensator else REMAP_TO_CONTROLLER)
        controller = make(ControllerNode, 'controller')
        if use_compensator:
            make(CompensatorNode, 'compensator')
        probe = None
        if record:
            probe = Probe(plant.config.period, context=context)
            nodes.append(probe)
        ex = EXECUTORS[executor](context=context)
        for node in nodes:
            ex.add_node(node)
        start = time.perf_counter()
        # EventsExecutor.spin_until_future_complete() does not return when Ctrl-C shuts the
        # context down (rclpy Jazzy); a bounded spin_once loop does.
        deadline = start + timeout
        while not plant.done.done() and time.perf_counter() < deadline:
            ex.spin_once(timeout_sec=0.1)
        wall = time.perf_counter() - start
        if not plant.done.done():
            raise TimeoutError(f'graph did not finish {duration} s of sim time in {timeout} s')
        # Let the probe take the last messages of the final step.
        deadline = time.perf_counter() + 1.0
        n = plant.total_steps
        while (record and time.perf_counter() < deadline
               and not _complete(probe, n - 1, use_compensator)):
            ex.spin_once(timeout_sec=0.01)
        threshold = controller.config.contact_threshold
        result = _series(probe, plant, n, use_compensator, threshold) if record else None
        ex.shutdown()
        counters = {node.get_name(): dict(node.counters) for node in nodes
                    if hasattr(node, 'counters')}
        return GraphRun(result=result, wall_time=wall, steps=n, counters=counters,
                        sim_time=n * plant.config.period)
    finally:
        for node in nodes:
            if hasattr(node, 'shutdown'):
                node.shutdown()  # e.g. the compensator saves its weights
            node.destroy_node()
        rclpy.try_shutdown(context=context)


def _required(with_compensator):
    return set(REQUIRED) | ({CORRECTION, DESIRED_TRAJECTORY} if with_compensator else set())


def _complete(probe, k, with_compensator):
    return _required(with_compensator) <= set(probe.rows.get(k, {}))


def _series(probe, plant, n, with_correction, threshold):
    arm = TwoLinkArm(plant.config.arm)
    rows = []
    for k in range(n):
        if not _complete(probe, k, with_correction):
            missing = sorted(_required(with_correction) - set(probe.rows.get(k, {})))
            raise RuntimeError(f'step {k}: no message on {", ".join(missing)}')
        r = probe.rows[k]
        desired = r.get(DESIRED_TRAJECTORY, r[REFERENCE_TRAJECTORY])
        js, wr = r[JOINT_STATES], r[WRENCH]
        q = tuple(js.position)
        x, y = arm.forward_kinematics(q)
        phi = (r[CORRECTION].vector.y, r[CORRECTION].vector.x) if with_correction else (0.0, 0.0)
        rows.append((probe.steps.time(k), *q, *js.velocity, wr.wrench.force.x,
                     wr.wrench.force.y, x, y,
                     *reference_array(reference_from_msg(desired)),
                     *reference_array(reference_from_msg(r[REFERENCE_TRAJECTORY])),
                     r[TARGET_WRENCH].wrench.force.x, *r[JOINT_COMMAND].effort, *phi))
    a = np.array(rows, dtype=float).reshape(n, 26)
    return SimulationResult(t=a[:, 0], q=a[:, 1:3], qd=a[:, 3:5], force=a[:, 5:7],
                            tool=a[:, 7:9], desired=a[:, 9:15], reference=a[:, 15:21],
                            desired_force=a[:, 21], tau=a[:, 22:24], phi=a[:, 24:26],
                            contact=a[:, 5] > threshold)


def main(args=None):
    """Run one scenario in-process and print a summary line."""
    parser = argparse.ArgumentParser(prog='ros2 run nnref graph',
                                     description='Run the whole nnref graph in one process.')
    parser.add_argument('--scenario', default='compensated',
                        choices=SCENARIO_NAMES)
    parser.add_argument('--duration', type=float, default=None,
                        help="sim time [s] (default: the plant's parameter, 5.0)")
    parser.add_argument('--executor', default='events', choices=tuple(EXECUTORS))
    parser.add_argument('--params-file', action='append', default=None,
                        help='parameter files to use instead of the scenario files')
    ns = parser.parse_args(sys.argv[1:] if args is None else args)
    for signum in (signal.SIGINT, signal.SIGTERM):  # both stop like Ctrl-C, also when the
        signal.signal(signum, signal.default_int_handler)  # shell started us in background
    if ns.duration is not None and not ns.duration >= 0.005:
        print('graph: error: --duration must be at least one period (0.005 s)', file=sys.stderr)
        return 2
    try:
        run = run_graph(ns.scenario, ns.duration, param_files=ns.params_file,
                        executor=ns.executor)
    except (ConfigurationError, TimeoutError) as exc:
        print(f'graph: {exc}', file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print('graph: interrupted', file=sys.stderr)
        return 130
    r = run.result
    after = r.t >= 0.5
    last = r.t >= r.t[-1] - 1.0
    f_err = r.desired_force - r.force[:, 0]
    y_err = r.desired[:, 1] - r.tool[:, 1]
    print(f'{ns.scenario}: {run.steps} steps in {run.wall_time:.2f} s wall '
          f'({run.sim_time / run.wall_time:.1f}x real time, {ns.executor} executor); '
          f'RMS force error last 1 s {np.sqrt(np.mean(f_err[last] ** 2)):.3f} N; '
          f'RMS y error after 0.5 s {1e3 * np.sqrt(np.mean(y_err[after] ** 2)):.3f} mm')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
