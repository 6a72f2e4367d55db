"""The drive's own command watchdog (real time): it stops when commands stop (no rclpy)."""

import math

import numpy as np
import pytest

from nnref.core.drive import BRAKED, BRAKING, Drive, DriveConfig, RUNNING
from nnref.core.protective_stop import ProtectiveStopConfig
from nnref.core.scenarios import scenario, SCENARIO_NAMES
from nnref.core.simulation import ClosedLoop


def test_the_drive_stops_after_the_configured_misses_in_a_row():
    drive = Drive(DriveConfig(missed_commands=3))
    for k, fresh in enumerate((False, False, True, False, False)):
        assert not drive.cycle(k, fresh)
    assert drive.state == RUNNING and drive.missed == 2
    assert drive.cycle(5, False) and drive.state == BRAKING and drive.stopped_at == 5
    assert not drive.cycle(6, True)  # latched: a fresh command does not restart it
    assert drive.state == BRAKING


def test_the_brake_is_a_saturated_damping_then_the_brakes_hold():
    c = DriveConfig(missed_commands=1, brake_damping=20.0, brake_torque=50.0)
    drive = Drive(c)
    assert drive.torque((7.0, -3.0), (1.0, 1.0)) == (7.0, -3.0)  # running: the command
    drive.cycle(0, False)
    assert drive.torque((7.0, -3.0), (1.0, -10.0)) == (-20.0, 50.0)
    assert drive.state == BRAKING
    assert drive.torque((7.0, -3.0), (0.5 * c.standstill_speed, 0.0)) == (0.0, 0.0)
    assert drive.state == BRAKED
    assert drive.torque((7.0, -3.0), (5.0, 5.0)) == (0.0, 0.0)  # held: stays held


def tool_speed(plant):
    q1, q2, w1, w2 = plant.state
    _, _, j11, j12, j21, j22 = plant.arm.kinematics(q1, q2)
    return math.hypot(j11 * w1 + j12 * w2, j21 * w1 + j22 * w2)


def frozen_controller(name, frozen_at, drive):
    """Run ``name`` until ``frozen_at`` s, then keep the last torque until the drive stops it.

    Return the peak tool speed [m/s] and contact force [N] from the freeze until the arm is
    held, and the steps that took.
    """
    loop = ClosedLoop(scenario(name))
    tau = (0.0, 0.0)
    for _ in range(int(round(frozen_at / scenario(name).plant.period))):
        tau = loop.step()[4]
    plant = loop.plant
    speed = force = 0.0
    for k in range(2000):
        drive.cycle(k, fresh=False)
        applied = drive.torque(tau, plant.state[2:])
        if drive.state == BRAKED:
            plant.hold()
            return speed, force, k
        plant.step(applied)
        speed = max(speed, tool_speed(plant))
        force = max(force, abs(plant.true_contact_force()[0]))
    raise AssertionError(f'{name}: not held 2000 steps after the freeze at {frozen_at} s')


@pytest.mark.slow
@pytest.mark.timeout(600)
@pytest.mark.parametrize('name', SCENARIO_NAMES)
def test_a_frozen_controller_never_drives_the_arm_past_the_protective_limits(name):
    """With the defaults (20 missed cycles, as Franka), frozen at every 0.1 s of a 5 s run."""
    limits = ProtectiveStopConfig()
    peaks = [frozen_controller(name, t, Drive()) for t in np.arange(0.1, 5.0, 0.1)]
    speed = max(p[0] for p in peaks)
    force = max(p[1] for p in peaks)
    print(f'{name}: peak tool speed {speed:.3f} m/s, force {force:.1f} N, held after at most '
          f'{max(p[2] for p in peaks)} steps')
    assert speed < limits.speed_limit and force < limits.force_limit


def test_without_the_drive_watchdog_the_arm_runs_away():
    """What the watchdog prevents: the last torque held for 10 s slides the tool along the wall.

    (In the graph, issue 19 item 5 measured 2593 N and 21.6 m/s after 3 s.)
    """
    limits = ProtectiveStopConfig()
    speed = 0.0
    for frozen_at in (1.0, 2.0, 3.0):
        loop = ClosedLoop(scenario('compensated'))
        for _ in range(int(round(frozen_at / 0.005))):
            tau = loop.step()[4]
        for _ in range(2000):
            loop.plant.step(tau)
            speed = max(speed, tool_speed(loop.plant))
    assert speed > limits.speed_limit
