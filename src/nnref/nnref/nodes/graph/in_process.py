"""The whole graph in one process on one executor (``ros2 run nnref graph``).

Same nodes, same topics and the same ``--ros-args`` as the multi-process graph
(``spec.graph``: parameter files, remaps, start counts, read by rclpy as in every process);
used by the tests and by users who want a quick, deterministic run. A probe node records what
crosses the topics.
"""

import argparse
from dataclasses import dataclass
import signal
import sys
import time

import numpy as np
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions

from nnref.core.model import TwoLinkArm
from nnref.core.scenarios import SCENARIO_NAMES
from nnref.core.signals import reference_tuple
from nnref.core.simulation import SERIES, SimulationResult
from nnref.lockstep.spec import graph, node_class, SpecError
from nnref.lockstep.topics import (
    CORRECTION,
    DESIRED_TRAJECTORY,
    GRAPH_PROBE,
    JOINT_COMMAND,
    JOINT_STATES,
    REFERENCE_TRAJECTORY,
    TARGET_WRENCH,
    WRENCH,
)
from nnref.nodes.interface.messages import MESSAGE_TYPES, reference_from_msg, StepClock
from nnref.nodes.interface.qos import STEP_QOS
from nnref.nodes.runtime.main import frozen_heap, ros_error_line
from nnref.nodes.runtime.param_files import check_params_files, declared_names
from nnref.nodes.runtime.parameters import ConfigurationError

EXECUTORS = {'events': EventsExecutor, 'single': SingleThreadedExecutor}
RECORDED = (JOINT_STATES, WRENCH, DESIRED_TRAJECTORY, REFERENCE_TRAJECTORY, TARGET_WRENCH,
            JOINT_COMMAND, CORRECTION)
REQUIRED = (JOINT_STATES, WRENCH, REFERENCE_TRAJECTORY, TARGET_WRENCH, JOINT_COMMAND)
NAMES = tuple(name for name in SERIES if name != 'true_force')
"""The series a graph run has (the noise-free contact force is not on any topic)."""


class Probe(Node):
    """Stores every message of the interface topics by step index."""

    def __init__(self, period, **kwargs):
        """Subscribe to the interface topics."""
        super().__init__(GRAPH_PROBE, **kwargs)
        self.steps = StepClock(period)
        self.rows = {}
        for topic in RECORDED:
            self.create_subscription(MESSAGE_TYPES[topic], topic, self._store(topic), STEP_QOS)

    def _store(self, topic):
        def callback(msg):
            self.rows.setdefault(self.steps.index(msg.header.stamp), {})[topic] = msg
        return callback


@dataclass
class GraphRun:
    """A finished in-process run: the series seen on the topics and the wall time.

    wall_time: from the plant's first step to its last [s] (as the multi-process runs and the
    messaging floor are timed: start-up and discovery are not steps).
    """

    result: SimulationResult
    wall_time: float
    steps: int
    counters: dict
    sim_time: float


def run_graph(scenario='compensated', duration=5.0, param_files=None, executor='events',
              compensator=None, overrides=None, timeout=120.0, domain_id=None, record=True):
    """Run the graph of ``scenario`` in-process for ``duration`` sim seconds.

    param_files: files for every node instead of its own and the scenario's. compensator:
    None = run it when the scenario has one (compensated); True/False forces it. overrides:
    {node: {param: value}} applied after the files. record: False runs the graph without the
    probe (for timing the nodes alone); the GraphRun's result is then None.
    Returns a GraphRun; raises ConfigurationError (one line) for a bad scenario, file or
    value, TimeoutError if the run does not finish within ``timeout`` wall seconds.
    """
    try:
        spec = graph(scenario, compensator=compensator,
                     extra_subscribers=(GRAPH_PROBE,) if record else (),
                     processes=False, files=param_files)
    except SpecError as exc:
        raise ConfigurationError(str(exc)) from None
    for run in spec.runs:  # as every node's main does (runtime.main.run_node)
        try:
            check_params_files(run.ros_args(), run.name, declared_names(node_class(run.name)))
        except ConfigurationError as exc:
            raise ConfigurationError(f'{run.name}: {exc}') from None
    extra = {name: dict(values) for name, values in (overrides or {}).items()}
    if duration is not None:
        extra.setdefault('plant', {}).setdefault('duration', float(duration))
    context = Context()
    # No rclpy signal handlers: they would not stop this loop; Ctrl-C raises
    # KeyboardInterrupt in the caller's thread as usual (and main() maps SIGTERM to it).
    rclpy.init(context=context, domain_id=domain_id,
               signal_handler_options=SignalHandlerOptions.NO)
    nodes = []
    try:
        for run in spec.runs:
            given = [Parameter(name, value=value)
                     for name, value in extra.get(run.name, {}).items()]
            try:
                nodes.append(node_class(run.name)(
                    context=context, cli_args=run.ros_args(), use_global_arguments=False,
                    parameter_overrides=given))
            except _rclpy.RCLError as exc:
                raise ConfigurationError(f'{run.name}: {ros_error_line(exc)}') from None
        by_name = {node.get_name(): node for node in nodes}
        plant, controller = by_name['plant'], by_name['controller']
        probe = None
        if record:
            probe = Probe(plant.config.period, context=context)
            nodes.append(probe)
        ex = EXECUTORS[executor](context=context)
        for node in nodes:
            ex.add_node(node)
        # EventsExecutor.spin_until_future_complete() does not return when Ctrl-C shuts the
        # context down (rclpy Jazzy); a bounded spin_once loop does.
        with frozen_heap():  # as in every node process (runtime.main.run_node)
            deadline = time.monotonic() + timeout
            while not plant.done.done() and time.monotonic() < deadline:
                ex.spin_once(timeout_sec=0.1)
            end = time.monotonic()
        if not plant.done.done():
            raise TimeoutError(f'graph did not finish {duration} s of sim time in {timeout} s')
        # Let the probe take the last messages of the final step.
        required = set(REQUIRED) | ({CORRECTION, DESIRED_TRAJECTORY} if spec.compensator
                                    else set())
        deadline = time.monotonic() + 1.0
        n = plant.total_steps
        while (record and time.monotonic() < deadline
               and not required <= set(probe.rows.get(n - 1, {}))):
            ex.spin_once(timeout_sec=0.01)
        threshold = controller.config.contact_threshold
        result = _series(probe, plant, n, required, threshold) if record else None
        ex.shutdown()
        counters = {node.get_name(): node.report() for node in nodes if node is not probe}
        return GraphRun(result=result, wall_time=end - plant.started_at, steps=n,
                        counters=counters, sim_time=n * plant.config.period)
    finally:
        for node in nodes:
            if hasattr(node, 'shutdown'):
                node.shutdown()  # e.g. the compensator saves its weights
            node.destroy_node()
        rclpy.try_shutdown(context=context)


def _series(probe, plant, n, required, threshold):
    """Return the SimulationResult of the probe's messages of steps 0 .. n-1."""
    arm = TwoLinkArm(plant.config.arm)
    rows = []
    for k in range(n):
        r = probe.rows.get(k, {})
        if not required <= set(r):
            raise RuntimeError(f'step {k}: no message on {", ".join(sorted(required - set(r)))}')
        desired = r.get(DESIRED_TRAJECTORY, r[REFERENCE_TRAJECTORY])
        js, force = r[JOINT_STATES], r[WRENCH].wrench.force
        q = tuple(js.position)
        correction = r.get(CORRECTION)
        phi = (correction.vector.y, correction.vector.x) if correction else (0.0, 0.0)
        rows.append((probe.steps.time(k), *q, *js.velocity, force.x, force.y,
                     *arm.forward_kinematics(q),
                     *reference_tuple(reference_from_msg(desired)),
                     *reference_tuple(reference_from_msg(r[REFERENCE_TRAJECTORY])),
                     r[TARGET_WRENCH].wrench.force.x, *r[JOINT_COMMAND].effort, *phi,
                     force.x > threshold))
    return SimulationResult.from_rows(rows, NAMES)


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
        print(f'graph: error: {exc}', file=sys.stderr)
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
