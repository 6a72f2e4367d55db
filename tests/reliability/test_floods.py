"""A foreign flood on an input of a lockstep cell (issue 19 item 4), from a separate process.

The cell (plant, controller, task, compensator) runs as separate `ros2 run` processes, like
the scripts start it; ``flood.py`` publishes on one input of the graph as fast as it can, for
3 s from 1 s of sim time: messages the graph rejects or ignores (stamped step 0, long
answered). No step may time out (no 'command_timeout', no step re-published), every step is
commanded and the torques equal the clean core run's.
"""

import os
import re
import signal
import sys

import numpy as np
from outage import step_of
from processes import node_args, own_context
import pytest

from nnref.core.scenarios import scenario
from nnref.core.simulation import simulate

DURATION = 8.0
N = 1600
FLOOD = 3.0
HERE = os.path.dirname(os.path.abspath(__file__))
CELL = ('controller', 'trajectory', 'compensator')


class Commands:
    """A test node that notes every command of the cell, by step (the first one of a step)."""

    def __init__(self, context):
        from rclpy.node import Node
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from sensor_msgs.msg import JointState

        from nnref.lockstep.topics import JOINT_COMMAND

        self.node = Node('commands', context=context)
        self.tau = {}
        self.subscription = self.node.create_subscription(
            JointState, JOINT_COMMAND, lambda m: self.tau.setdefault(step_of(m), tuple(m.effort)),
            QoSProfile(depth=10000, reliability=ReliabilityPolicy.RELIABLE))


def run_cell(procs, topic=None, key=''):
    """Run the cell (with a flood on ``topic``); return (commands by step, run wall time, log)."""
    import time

    with own_context(procs.domain_id) as (context, executor):
        commands = Commands(context)
        executor.add_node(commands.node)
        try:
            plant = start_cell(procs, topic, key, executor, commands)
            deadline = time.monotonic() + 5.0
            while len(commands.tau) < N and time.monotonic() < deadline:
                executor.spin_once(timeout_sec=0.01)
            assert plant.returncode == 0, procs.log('plant' + key)
            if topic is not None:
                assert procs.wait('flood' + key, 30) == 0, procs.log('flood' + key)
            for name in CELL:
                assert procs.stop(name + key, signal.SIGINT) == 0, procs.log(name + key)
        finally:
            commands.node.destroy_node()
    log = procs.log('plant' + key)
    times = {m.group(2): float(m.group(1)) for m in re.finditer(
        r'\[(\d+\.\d+)\] \[plant\]: (starting|finished)', log)}
    return commands.tau, times['finished'] - times['starting'], log


def start_cell(procs, topic, key, executor, commands):
    """Start the cell and the flood; spin until the plant exits; return the plant process."""
    import time

    for name in CELL:
        procs.start(name + key, node_args(name, 'compensated'))
    deadline = time.monotonic() + 60.0
    while commands.subscription.get_publisher_count() < 1:
        assert time.monotonic() < deadline, procs.log('controller' + key)
        executor.spin_once(timeout_sec=0.05)
    plant = procs.start('plant' + key, node_args('plant', 'compensated', '-p',
                                                 f'duration:={DURATION}'))
    if topic is not None:
        procs.start('flood' + key, [sys.executable, os.path.join(HERE, 'flood.py'), topic,
                                    str(FLOOD), '--after', 'sim time 1.00 s', '--log',
                                    plant.log])
    while plant.poll() is None:
        executor.spin_once(timeout_sec=0.01)
        for name in CELL:
            assert procs.procs[name + key].poll() is None, procs.log(name + key)
    return plant


@pytest.mark.slow
@pytest.mark.timeout(300)
@pytest.mark.parametrize('topic', ['/ft_sensor/wrench', '/joint_states',
                                   '/controller/reference_trajectory',
                                   '/controller/joint_command', '/desired_trajectory'])
def test_a_flood_on_an_input_never_times_a_step_out(procs, topic):
    """The flooded run commands every step, on time, with the clean core run's torques."""
    tau, flooded, log = run_cell(procs, topic, '_flooded')
    sent = procs.log('flood_flooded').strip().splitlines()[-1]
    _, clean, _ = run_cell(procs, None, '_clean')
    core = simulate(scenario('compensated'), DURATION)
    assert sorted(tau) == list(range(N))
    difference = float(np.max(np.abs(np.array([tau[k] for k in range(N)]) - core.tau)))
    print(f'{topic}: flood {sent}; run {flooded:.2f} s flooded, {clean:.2f} s clean '
          f'({flooded / clean:.2f}x); max |tau - core| {difference:.1e} N m')
    assert 'command_timeout' not in log and 'steps_resent' not in log
    assert difference == 0.0
