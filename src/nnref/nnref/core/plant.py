"""The real robot: two-link arm, joint friction, wall and force sensor (eqs. 1-2)."""

from dataclasses import dataclass
import math

import numpy as np

from nnref.core.friction import JointFriction
from nnref.core.kernels import choose
from nnref.core.model import TwoLinkArm, TwoLinkParameters
from nnref.core.schema import check, param, section
from nnref.core.signals import Measurement
from nnref.core.timing import period_param
from nnref.core.wall import Wall

try:
    from nnref.core import _rk4
except ImportError:  # a source tree that was never built (colcon build compiles _rk4.c)
    _rk4 = None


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
    and integrates it with ``substeps`` classical Runge-Kutta (RK4) steps.

    kernel: 'python' integrates with ``_dynamics`` below (the reference); 'c' with the compiled
    twin ``nnref.core._rk4`` (``_rk4.c``: the same operations in the same order, bit for bit
    the same result, about 10x faster); 'auto' (default) picks 'c' when it is built.
    """

    def __init__(self, config=PlantConfig(), kernel='auto'):
        """Place the arm at rest at ``config.initial_position``."""
        self.kernel = choose(kernel, _rk4, 'nnref.core._rk4')
        self.config = config
        self.arm = TwoLinkArm(config.arm)
        self.friction = config.friction
        self.wall = config.wall
        self._h = config.period / config.substeps
        self._substeps = int(config.substeps)
        self._accelerations = _dynamics(self.arm, self.friction, self.wall)
        self._model = (_rk4.model(kernel_constants(self.arm, self.friction, self.wall, self._h,
                                                   self._substeps))
                       if self.kernel == 'c' else None)
        self._rng = np.random.default_rng(config.sensor.seed)
        self.reset()

    def reset(self):
        """Return to the initial state at t = 0."""
        x0, y0 = self.config.initial_position
        q1, q2 = self.arm.inverse_kinematics(x0, y0, self.config.elbow)
        self.state = (q1, q2, 0.0, 0.0)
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
        qdd1, qdd2 = self._accelerations(q1, q2, qd1, qd2, tau1, tau2)
        return (qd1, qd2, qdd1, qdd2)

    def step(self, tau):
        """Apply joint torques ``tau`` (two floats) for one control period.

        Classical RK4 on the state (q1, q2, qd1, qd2), written out in scalars: the same
        operations in the same order as ``s + h/6 (k1 + 2 k2 + 2 k3 + k4)`` on tuples, so the
        result is bit for bit that of the textbook form, without its per-stage allocations.
        """
        tau1, tau2 = float(tau[0]), float(tau[1])
        if not (math.isfinite(tau1) and math.isfinite(tau2)):
            raise ValueError(f'non-finite joint torque {tau!r}')
        if self.kernel == 'c':
            self.state = _rk4.step(self.state, tau1, tau2, self._model)
        else:
            self.state = self._rk4_python(tau1, tau2)
        self.applied_torque = (tau1, tau2)
        self.step_index += 1

    def _rk4_python(self, tau1, tau2):
        h = self._h
        half = 0.5 * h
        h6 = h / 6.0
        acc = self._accelerations
        q1, q2, w1, w2 = self.state
        for _ in range(self._substeps):
            # k1 = (w, a), k2 = (v, b), k3 = (u, c), k4 = (z, d)
            a1, a2 = acc(q1, q2, w1, w2, tau1, tau2)
            v1, v2 = w1 + half * a1, w2 + half * a2
            b1, b2 = acc(q1 + half * w1, q2 + half * w2, v1, v2, tau1, tau2)
            u1, u2 = w1 + half * b1, w2 + half * b2
            c1, c2 = acc(q1 + half * v1, q2 + half * v2, u1, u2, tau1, tau2)
            z1, z2 = w1 + h * c1, w2 + h * c2
            d1, d2 = acc(q1 + h * u1, q2 + h * u2, z1, z2, tau1, tau2)
            q1 = q1 + h6 * (w1 + 2.0 * v1 + 2.0 * u1 + z1)
            q2 = q2 + h6 * (w2 + 2.0 * v2 + 2.0 * u2 + z2)
            w1 = w1 + h6 * (a1 + 2.0 * b1 + 2.0 * c1 + d1)
            w2 = w2 + h6 * (a2 + 2.0 * b2 + 2.0 * c2 + d2)
        return (q1, q2, w1, w2)

    def true_contact_force(self):
        """Return the noise-free contact force (F_x, F_y) at the current state [N]."""
        q1, q2 = self.state[0], self.state[1]
        x, y = self.arm.kinematics(q1, q2)[:2]
        return self.wall.contact_force(x, y)

    def measure(self):
        """Return the sensor readings at the current step (force with bias and noise)."""
        fx, fy = self.true_contact_force()
        sensor = self.config.sensor
        bx, by = sensor.force_bias
        if bx != 0.0 or by != 0.0:
            fx, fy = fx + bx, fy + by
        if sensor.force_noise_std > 0.0:
            nx, ny = self._rng.normal(0.0, sensor.force_noise_std, 2)
            fx, fy = fx + float(nx), fy + float(ny)
        q1, q2, qd1, qd2 = self.state
        return Measurement(self.time, (q1, q2), (qd1, qd2), (fx, fy), self.applied_torque)

    def energy(self):
        """Return kinetic + gravitational + elastic wall energy [J] (for conservation tests)."""
        q1, q2, qd1, qd2 = self.state
        x, y = self.arm.kinematics(q1, q2)[:2]
        return (self.arm.kinetic_energy((q1, q2), (qd1, qd2))
                + self.arm.potential_energy((q1, q2)) + self.wall.potential_energy(x, y))


def kernel_constants(arm, friction, wall, h, substeps):
    """Return the named constants of ``_rk4.model``: {name: value} (the names of ``_rk4.c``)."""
    (b1, b2), (c1, c2) = friction.viscous, friction.coulomb
    constants = dict(a1=arm.a1, a2=arm.a2, a3=arm.a3, g1=arm.g1, g2=arm.g2, l1=arm.l1,
                     l2=arm.l2, viscous1=b1, viscous2=b2, coulomb1=c1, coulomb2=c2,
                     velocity_scale=friction.velocity_scale, position=wall.position,
                     stiffness=wall.stiffness, slope=wall.slope, amplitude=wall.amplitude,
                     wavelength=wall.wavelength, h=h)
    return {**{name: float(v) for name, v in constants.items()}, 'profile': wall.profile,
            'substeps': int(substeps)}


def _dynamics(arm, friction, wall):
    """Return accelerations(q1, q2, qd1, qd2, tau1, tau2) -> (qdd1, qdd2) of eqs. (1)-(2).

    The hot path of ``Plant.step``: the arm's scalar kernels (``inertia_terms``,
    ``bias_terms``, ``kinematics``) and the friction torque inlined, with their constants bound
    once and the shared sines and cosines computed once; the contact force is the wall's own
    ``contact_force`` (the contact law is written once). Every expression keeps the operation
    order of the kernels it inlines, so the result is bit for bit that of composing them
    (tests/core compare the two).
    """
    sin, cos, tanh = math.sin, math.cos, math.tanh
    k1, k2, k3, g1, g2 = arm.a1, arm.a2, arm.a3, arm.g1, arm.g2
    l1, l2 = arm.l1, arm.l2
    neg_l1, neg_l2 = -l1, -l2
    (b1, b2), (c1, c2), vs = friction.viscous, friction.coulomb, friction.velocity_scale
    contact_force = wall.contact_force

    def accelerations(q1, q2, qd1, qd2, tau1, tau2):
        a2c = k2 * cos(q2)
        d11 = k1 + 2.0 * a2c
        d12 = k3 + a2c
        a2s = k2 * sin(q2)
        q12 = q1 + q2
        s1, cq1 = sin(q1), cos(q1)
        s12, c12 = sin(q12), cos(q12)
        x = l1 * cq1 + l2 * c12  # also J21
        j11 = neg_l1 * s1 - l2 * s12
        j12 = neg_l2 * s12
        j22 = l2 * c12
        fx, fy = contact_force(x, l1 * s1 + l2 * s12)
        r1 = (tau1 - (-a2s * (2.0 * qd1 * qd2 + qd2 * qd2) + g1 * cq1 + g2 * c12)
              - (b1 * qd1 + c1 * tanh(qd1 / vs)) - (j11 * fx + x * fy))
        r2 = (tau2 - (a2s * qd1 * qd1 + g2 * c12)
              - (b2 * qd2 + c2 * tanh(qd2 / vs)) - (j12 * fx + j22 * fy))
        det = d11 * k3 - d12 * d12
        return (k3 * r1 - d12 * r2) / det, (d11 * r2 - d12 * r1) / det

    return accelerations
