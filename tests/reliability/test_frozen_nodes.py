"""A node stopped (SIGSTOP) for 10 s, then continued (issue 19 item 5), from separate processes.

Lockstep: the recorded compensated cell runs as separate `ros2 run` processes; one node is
stopped at 1 s of sim time for 10 s of wall time, then continued. Sim time stood still with
it: the bag must hold exactly the clean run's messages on every step topic, byte for byte
(/diagnostics, paced by the wall clock, is left out; its watchdogs may report). Before: the
compensator's 2 s wall watchdog paused learning and the controller held references after its
0.5 s wait and rejected them as 'stale' when they came (torques off the core by up to 7.1 N m
from step 201).

Real time: the 200 Hz plant does not wait. With the controller stopped, the drive's own
watchdog stops the arm after 20 missed commands (``nnref.core.drive``): no force above 100 N,
no tool speed above 1 m/s; after SIGCONT the controller commands again (before: 2593 N,
21.6 m/s, then every joint state rejected as out of bounds and no command ever again).
"""

import signal
import time

from mcap.reader import make_reader
import numpy as np
from outage import step_of
from processes import node_args, recorder_args
import pytest

from nnref.analysis.reader import read_bag
from nnref.core.drive import DriveConfig
from nnref.core.protective_stop import ProtectiveStopConfig
from nnref.lockstep.spec import PRIORITIES
from nnref.lockstep.topics import DIAGNOSTICS

DURATION = 5.0
STEPS = 1000
FROZEN = 10.0
CELL = ('recorder', 'controller', 'trajectory', 'compensator')


def step_messages(path):
    """Return {topic: [CDR bytes, ...]} of every topic of the bag but /diagnostics."""
    out = {}
    with open(path, 'rb') as f:
        for _, channel, message in make_reader(f).iter_messages(log_time_order=False):
            if channel.topic != DIAGNOSTICS:
                out.setdefault(channel.topic, []).append(bytes(message.data))
    return out


def run_cell(procs, directory, key, frozen=None, seconds=FROZEN, duration=DURATION,
             timing=()):
    """Run the recorded cell; stop node ``frozen`` at 1 s of sim time for ``seconds``.

    timing: extra arguments of every node (real time). Returns the bag's path.
    """
    bag = directory / f'{key}.mcap'
    procs.start(f'recorder_{key}', recorder_args(bag))
    for name in CELL[1:]:
        procs.start(f'{name}_{key}', node_args(name, 'compensated', *timing))
    procs.start(f'plant_{key}', node_args('plant', 'compensated', *timing,
                                          '-p', f'duration:={duration}', recorded=True))
    alive = tuple(f'{name}_{key}' for name in CELL)
    if timing:
        # Real time on a shared machine: the graph under SCHED_FIFO once it is up, as
        # scripts/demo.sh --fifo and the bench run it (a loaded machine starves it otherwise).
        procs.wait_for(f'plant_{key}', 'handshake:', 120, also_alive=alive)
        for name, priority in PRIORITIES.items():
            if not procs.fifo(f'{name}_{key}', priority):
                pytest.skip('real time needs SCHED_FIFO here (chrt refused: CAP_SYS_NICE)')
    if frozen is not None:
        procs.wait_for(f'plant_{key}', 'sim time 1.00 s', 120, also_alive=alive)
        procs.signal(f'{frozen}_{key}', signal.SIGSTOP)
        time.sleep(seconds)
        procs.signal(f'{frozen}_{key}', signal.SIGCONT)
    procs.wait_for(f'plant_{key}', 'finished', 180, also_alive=alive)
    assert procs.wait(f'plant_{key}', 30) == 0, procs.log(f'plant_{key}')
    for name in CELL:  # the recorder last, as the scripts stop it
        assert procs.stop(f'{name}_{key}', signal.SIGINT) == 0, procs.log(f'{name}_{key}')
    for name in ('plant', *CELL):
        assert 'Traceback' not in procs.log(f'{name}_{key}'), procs.log(f'{name}_{key}')
    return bag


@pytest.mark.slow
@pytest.mark.timeout(600)
@pytest.mark.parametrize('frozen', ['plant', 'controller', 'trajectory', 'compensator',
                                    'recorder'])
def test_lockstep_rides_out_a_stopped_node_bit_for_bit(procs, tmp_path, frozen):
    """The bag of a run with ``frozen`` stopped for 10 s is the clean run's, byte for byte."""
    clean = step_messages(run_cell(procs, tmp_path, 'clean'))
    bag = run_cell(procs, tmp_path, 'frozen', frozen)
    stopped = step_messages(bag)
    assert sorted(stopped) == sorted(clean)
    for topic, messages in clean.items():
        assert len(messages) == STEPS, (topic, len(messages))  # every step once, no repeat
        assert stopped[topic] == messages, topic
    reports = [log for log in (procs.log(f'{name}_frozen') for name in ('plant', *CELL))
               if 'sensors_lost' in log or 'inputs_lost' in log or 'command_timeout' in log]
    print(f'{frozen} stopped {FROZEN:.0f} s: {sum(map(len, stopped.values()))} step messages, '
          f'equal to the clean run; watchdog reports in {len(reports)} node logs')


@pytest.mark.slow
@pytest.mark.timeout(300)
def test_real_time_drive_stops_the_arm_when_the_controller_is_stopped(procs, tmp_path):
    """Controller stopped 3 s in a 200 Hz run: the drive brakes, the limits hold, it commands."""
    bag = read_bag(run_cell(procs, tmp_path, 'realtime', 'controller', seconds=3.0,
                            duration=8.0, timing=('-p', 'timing:=realtime')))
    plant = procs.log('plant_realtime')
    assert 'drive_stop: no command for 20 cycles' in plant, plant[-3000:]
    force = np.array([m.wrench.force.x for _, m in bag.messages['/ft_sensor/wrench']])
    limits = ProtectiveStopConfig()
    assert force.max() < limits.force_limit, force.max()
    # The tool speed from the joint states (the plant's own measurement).
    from nnref.core.model import TwoLinkArm
    from nnref.core.scenarios import scenario

    arm = TwoLinkArm(scenario('compensated').plant.arm)
    speeds = []
    for _, m in bag.messages['/joint_states']:
        _, _, j11, j12, j21, j22 = arm.kinematics(*m.position)
        w1, w2 = m.velocity
        speeds.append(np.hypot(j11 * w1 + j12 * w2, j21 * w1 + j22 * w2))
    assert max(speeds) < limits.speed_limit, max(speeds)
    # After SIGCONT the controller commands again (the drive stays stopped until restart).
    stop = next(step_of(m) for _, m in bag.messages['/diagnostics']
                for s in m.status if s.name == 'plant' and 'drive_stop' in s.message)
    commands = sorted({step_of(m) for _, m in bag.messages['/controller/joint_command']})
    assert commands[-1] > stop + DriveConfig().missed_commands, (stop, commands[-5:])
    print(f'real time, controller stopped 3 s: drive stop at step {stop}; max force '
          f'{force.max():.1f} N, max tool speed {max(speeds):.3f} m/s; the controller commanded '
          f'again up to step {commands[-1]}')
