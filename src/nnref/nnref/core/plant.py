"""The real robot: two-link arm, joint friction, wall and force sensor (eqs. 1-2)."""

from dataclasses import dataclass
import math

import numpy as np

from nnref.core.friction import friction_torque, JointFriction
from nnref.core.kernel import kernel
from nnref.core.model import bias_terms, inertia_terms, kinematics, TwoLinkArm, TwoLinkParameters
from nnref.core.schema import check, param, section
from nnref.core.signals import Measurement
from nnref.core.timing import period_param
from nnref.core.wall import contact_force, Wall


@dataclass(frozen=True)
class SensorConfig:
    """The force/torque sensor: F_read = F_e + bias + noise, noise ~ N(0, force_noise_std^2).

    The noise is drawn per axis and step from a generator seeded with ``seed``, so a run with
    noise is repeatable bit for bit.
    """

    force_noise_std: float = param(0.0, 'F/T sensor noise standard deviation per axis', unit='N',
                                   low=0.0, high=1e3)
    force_bias: tuple = param((0.0, 0.0), 'F/T sensor bias (x, y)', unit='N', low=-1e3,
                              high=1e3)
    seed: int = param(0, 'seed of the sensor noise', low=0, high=2**31 - 1)

    def __post_init__(self):
        """Validate the sensor data."""
        check(self)


@dataclass(frozen=True)
class PlantConfig:
    """Everything that defines the simulated robot and its world.

    Attributes
    ----------
    arm: the true rigid-body model data.
    friction: the true joint friction.
    wall: the environment.
    sensor: the force/torque sensor (noise, bias).
    period: control period; the torque is held constant over it (zero-order hold) [s].
    substeps: RK4 sub-steps per control period.
    initial_position: tool position (x, y) at t = 0 [m], at rest.
    elbow: sign of q2 of the initial configuration.

    """

    arm: TwoLinkParameters = section(TwoLinkParameters, 'the true arm')
    friction: JointFriction = section(JointFriction, 'the true joint friction')
    wall: Wall = section(Wall, 'the environment')
    sensor: SensorConfig = section(SensorConfig, 'the force/torque sensor')
    period: float = period_param()
    substeps: int = param(10, 'RK4 sub-steps per control period', low=1, high=10000)
    initial_position: tuple = param((0.48, 0.0), 'tool position at t = 0, at rest', unit='m',
                                    low=-10.0, high=10.0)
    elbow: float = param(1.0, 'sign of q2 of the initial configuration', low=-1.0, high=1.0)

    def __post_init__(self):
        """Validate the plant configuration."""
        check(self)


class Plant:
    """Integrates D(q) qdd + C(q, qd) qd + G(q) = tau - tau_f(qd) - J^T F_e (eqs. 1-2).

    tau_e of eq. (1) is the joint torque of the contact force, J(q)^T F_e, and the joint
    friction tau_f(qd). Time advances in control periods: ``step(tau)`` holds tau for one period
    and integrates it with ``substeps`` classical Runge-Kutta (RK4) steps (``rk4_step``, the
    kernel the fused closed loop compiles; here it runs as plain Python).

    compiled: integrate with the numba-compiled ``rk4_step`` instead (``fused.plant_step``:
    the same kernel, bit for bit the same state, about 50 times faster; it imports numba and
    compiles once, cached on disk). The Gymnasium environment uses it; the ROS nodes do not.
    """

    def __init__(self, config=PlantConfig(), compiled=False):
        """Place the arm at rest at ``config.initial_position``."""
        self.config = config
        self._rk4 = rk4_step
        if compiled:
            from nnref.core.fused import plant_step

            self._rk4 = plant_step
        self.arm = TwoLinkArm(config.arm)
        self.friction = config.friction
        self.wall = config.wall
        self.model = plant_model(config)
        self._h = config.period / config.substeps
        self._substeps = int(config.substeps)
        self._sensor = sensor_params(config.sensor)
        self.reset()

    def reset(self):
        """Return to the initial state at t = 0."""
        self.state = initial_state(self.arm, self.config)
        self.step_index = 0
        self.applied_torque = (0.0, 0.0)
        self._rng = np.random.default_rng(self.config.sensor.seed)

    @property
    def time(self):
        """Simulation time t_k = k * period [s] (computed, so it never drifts)."""
        return self.step_index * self.config.period

    def derivative(self, state, tau1, tau2):
        """Return d/dt (q1, q2, qd1, qd2) for constant joint torques (tau1, tau2)."""
        q1, q2, qd1, qd2 = state
        qdd1, qdd2 = accelerations(self.model, q1, q2, qd1, qd2, tau1, tau2)
        return (qd1, qd2, qdd1, qdd2)

    def step(self, tau):
        """Apply joint torques ``tau`` (two floats) for one control period (``rk4_step``).

        Raises ValueError for a non-finite torque, and when the state it integrates to is not
        finite (the run has diverged).
        """
        tau1, tau2 = float(tau[0]), float(tau[1])
        if not (math.isfinite(tau1) and math.isfinite(tau2)):
            raise ValueError(f'non-finite joint torque {tau!r}')
        q1, q2, w1, w2 = self.state
        self.state = self._rk4(self.model, self._h, self._substeps, q1, q2, w1, w2, tau1, tau2)
        if not all(math.isfinite(v) for v in self.state):
            raise ValueError(diverged(self.time))
        self.applied_torque = (tau1, tau2)
        self.step_index += 1

    def hold(self):
        """Hold the joints for one control period, at rest: the drive's brakes are engaged.

        The state keeps q with zero speed; the applied torque is zero (``nnref.core.drive``).
        """
        q1, q2 = self.state[0], self.state[1]
        self.state = (q1, q2, 0.0, 0.0)
        self.applied_torque = (0.0, 0.0)
        self.step_index += 1

    def true_contact_force(self):
        """Return the noise-free contact force (F_x, F_y) at the current state [N]."""
        return true_contact_force(self.model, self.state[0], self.state[1])

    def measure(self):
        """Return the sensor readings at the current step (force with bias and noise)."""
        fx, fy = self.true_contact_force()
        nx = ny = 0.0
        if self.config.sensor.force_noise_std > 0.0:
            nx, ny = self._rng.normal(0.0, self.config.sensor.force_noise_std, 2)
        fx, fy = sensor_reading(self._sensor, fx, fy, float(nx), float(ny))
        q1, q2, qd1, qd2 = self.state
        return Measurement(self.time, (q1, q2), (qd1, qd2), (fx, fy), self.applied_torque)

    def energy(self):
        """Return kinetic + gravitational + elastic wall energy [J] (for conservation tests)."""
        q1, q2, qd1, qd2 = self.state
        x, y = self.arm.kinematics(q1, q2)[:2]
        return (self.arm.kinetic_energy((q1, q2), (qd1, qd2))
                + self.arm.potential_energy((q1, q2)) + self.wall.potential_energy(x, y))


def diverged(t):
    """Return the message of a run whose plant state is no longer finite at time t [s]."""
    return f'the plant state is not finite after t = {t:.3f} s (the closed loop diverged)'


def plant_model(config):
    """Return the plant's kernel constants: (arm, friction, wall) tuples of floats."""
    return (TwoLinkArm(config.arm).kernel_params(), config.friction.kernel_params(),
            config.wall.kernel_params())


def sensor_params(sensor):
    """Return (bias x, bias y, noisy) of the sensor for ``sensor_reading``."""
    bx, by = sensor.force_bias
    return (float(bx), float(by), sensor.force_noise_std > 0.0)


def initial_state(arm, config):
    """Return the state (q1, q2, 0, 0) at rest at ``config.initial_position``."""
    x0, y0 = config.initial_position
    q1, q2 = arm.inverse_kinematics(x0, y0, config.elbow)
    return (q1, q2, 0.0, 0.0)


@kernel
def sensor_reading(sensor, fx, fy, nx, ny):
    """Return the sensor's force: F_e + bias (when not zero) + noise (nx, ny, when noisy)."""
    bx, by, noisy = sensor
    if bx != 0.0 or by != 0.0:
        fx, fy = fx + bx, fy + by
    if noisy:
        fx, fy = fx + nx, fy + ny
    return fx, fy


@kernel
def true_contact_force(model, q1, q2):
    """Return the noise-free contact force (F_x, F_y) [N] at joint angles (q1, q2)."""
    arm, _, wall = model
    x, y, _, _, _, _ = kinematics(arm[5], arm[6], q1, q2)
    return contact_force(wall, x, y)


@kernel
def accelerations(model, q1, q2, qd1, qd2, tau1, tau2):
    """Return (qdd1, qdd2) of eqs. (1)-(2): D(q)^-1 (tau - h(q, qd) - tau_f(qd) - J^T F_e).

    model: ``plant_model``. Composed of the arm's kernels, the friction law and the contact
    law, each written once.
    """
    arm, friction, wall = model
    a1, a2, a3, g1, g2, l1, l2 = arm
    b1, b2, c1, c2, vs = friction
    d11, d12, d22 = inertia_terms(a1, a2, a3, q2)
    h1, h2 = bias_terms(a2, g1, g2, q1, q2, qd1, qd2)
    x, y, j11, j12, j21, j22 = kinematics(l1, l2, q1, q2)
    fx, fy = contact_force(wall, x, y)
    r1 = tau1 - h1 - friction_torque(b1, c1, vs, qd1) - (j11 * fx + j21 * fy)
    r2 = tau2 - h2 - friction_torque(b2, c2, vs, qd2) - (j12 * fx + j22 * fy)
    det = d11 * d22 - d12 * d12
    return (d22 * r1 - d12 * r2) / det, (d11 * r2 - d12 * r1) / det


@kernel
def rk4_step(model, h, substeps, q1, q2, w1, w2, tau1, tau2):
    """Return the state (q1, q2, qd1, qd2) after ``substeps`` classical RK4 steps of h [s].

    The torque is held constant. Written out in scalars: the same operations in the same
    order as ``s + h/6 (k1 + 2 k2 + 2 k3 + k4)`` on tuples, without per-stage allocations.
    """
    half = 0.5 * h
    h6 = h / 6.0
    for _ in range(substeps):
        # k1 = (w, a), k2 = (v, b), k3 = (u, c), k4 = (z, d)
        a1, a2 = accelerations(model, q1, q2, w1, w2, tau1, tau2)
        v1, v2 = w1 + half * a1, w2 + half * a2
        b1, b2 = accelerations(model, q1 + half * w1, q2 + half * w2, v1, v2, tau1, tau2)
        u1, u2 = w1 + half * b1, w2 + half * b2
        c1, c2 = accelerations(model, q1 + half * v1, q2 + half * v2, u1, u2, tau1, tau2)
        z1, z2 = w1 + h * c1, w2 + h * c2
        d1, d2 = accelerations(model, q1 + h * u1, q2 + h * u2, z1, z2, tau1, tau2)
        q1 = q1 + h6 * (w1 + 2.0 * v1 + 2.0 * u1 + z1)
        q2 = q2 + h6 * (w2 + 2.0 * v2 + 2.0 * u2 + z2)
        w1 = w1 + h6 * (a1 + 2.0 * b1 + 2.0 * c1 + d1)
        w2 = w2 + h6 * (a2 + 2.0 * b2 + 2.0 * c2 + d2)
    return (q1, q2, w1, w2)
