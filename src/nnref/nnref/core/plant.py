"""The real robot: two-link arm, joint friction, wall and force sensor (eqs. 1-2)."""

from dataclasses import dataclass, field
import math

import numpy as np

from nnref.core.friction import JointFriction
from nnref.core.model import TwoLinkArm, TwoLinkParameters
from nnref.core.signals import Measurement
from nnref.core.wall import Wall


@dataclass(frozen=True)
class PlantConfig:
    """Everything that defines the simulated robot and its world.

    Attributes
    ----------
    arm: the true rigid-body model data.
    friction: the true joint friction.
    wall: the environment.
    period: control period; the torque is held constant over it (zero-order hold) [s].
    substeps: RK4 sub-steps per control period.
    initial_position: tool position (x, y) at t = 0 [m], at rest.
    elbow: sign of q2 of the initial configuration.
    force_noise_std: standard deviation of the force-sensor noise per axis [N]; 0 = none.
    seed: seed of the sensor-noise generator.

    """

    arm: TwoLinkParameters = field(default_factory=TwoLinkParameters)
    friction: JointFriction = field(default_factory=JointFriction)
    wall: Wall = field(default_factory=Wall)
    period: float = 0.005
    substeps: int = 10
    initial_position: tuple = (0.48, 0.0)
    elbow: float = 1.0
    force_noise_std: float = 0.0
    seed: int = 0

    def __post_init__(self):
        """Validate the plant configuration."""
        if not self.period > 0.0:
            raise ValueError(f'period must be > 0 s: {self.period}')
        if int(self.substeps) != self.substeps or self.substeps < 1:
            raise ValueError(f'substeps must be an integer >= 1: {self.substeps}')
        if self.force_noise_std < 0.0:
            raise ValueError(f'force_noise_std must be >= 0 N: {self.force_noise_std}')


class Plant:
    """Integrates D(q) qdd + C(q, qd) qd + G(q) = tau - tau_f(qd) - J^T F_e (eqs. 1-2).

    tau_e of eq. (1) is the joint torque of the contact force, J(q)^T F_e, and the joint
    friction tau_f(qd). Time advances in control periods: ``step(tau)`` holds tau for one period
    and integrates it with ``substeps`` classical Runge-Kutta (RK4) steps.
    """

    def __init__(self, config=PlantConfig()):
        """Place the arm at rest at ``config.initial_position``."""
        self.config = config
        self.arm = TwoLinkArm(config.arm)
        self.friction = config.friction
        self.wall = config.wall
        self._h = config.period / config.substeps
        self._rng = np.random.default_rng(config.seed)
        self.reset()

    def reset(self):
        """Return to the initial state at t = 0."""
        x0, y0 = self.config.initial_position
        q1, q2 = self.arm.inverse_kinematics(x0, y0, self.config.elbow)
        self.state = (q1, q2, 0.0, 0.0)
        self.step_index = 0
        self.applied_torque = (0.0, 0.0)
        self._rng = np.random.default_rng(self.config.seed)

    @property
    def time(self):
        """Simulation time t_k = k * period [s] (computed, so it never drifts)."""
        return self.step_index * self.config.period

    def derivative(self, state, tau1, tau2):
        """Return d/dt (q1, q2, qd1, qd2) for constant joint torques (tau1, tau2)."""
        q1, q2, qd1, qd2 = state
        arm = self.arm
        d11, d12, d22 = arm._inertia_terms(q2)
        h1, h2 = arm._bias_terms(q1, q2, qd1, qd2)
        f1, f2 = self.friction.torque(qd1, qd2)
        x, y, j11, j12, j21, j22 = arm._kinematics(q1, q2)
        fx, fy = self.wall.contact_force(x, y)
        r1 = tau1 - h1 - f1 - (j11 * fx + j21 * fy)
        r2 = tau2 - h2 - f2 - (j12 * fx + j22 * fy)
        det = d11 * d22 - d12 * d12
        return (qd1, qd2, (d22 * r1 - d12 * r2) / det, (d11 * r2 - d12 * r1) / det)

    def step(self, tau):
        """Apply joint torques ``tau`` (two floats) for one control period."""
        tau1, tau2 = float(tau[0]), float(tau[1])
        if not (math.isfinite(tau1) and math.isfinite(tau2)):
            raise ValueError(f'non-finite joint torque {tau!r}')
        h = self._h
        half = 0.5 * h
        s = self.state
        f = self.derivative
        for _ in range(self.config.substeps):
            k1 = f(s, tau1, tau2)
            k2 = f(tuple(a + half * b for a, b in zip(s, k1)), tau1, tau2)
            k3 = f(tuple(a + half * b for a, b in zip(s, k2)), tau1, tau2)
            k4 = f(tuple(a + h * b for a, b in zip(s, k3)), tau1, tau2)
            s = tuple(a + h / 6.0 * (b1 + 2.0 * b2 + 2.0 * b3 + b4)
                      for a, b1, b2, b3, b4 in zip(s, k1, k2, k3, k4))
        self.state = s
        self.applied_torque = (tau1, tau2)
        self.step_index += 1

    def true_contact_force(self):
        """Return the noise-free contact force (F_x, F_y) at the current state [N]."""
        q1, q2 = self.state[0], self.state[1]
        x, y = self.arm._kinematics(q1, q2)[:2]
        return self.wall.contact_force(x, y)

    def measure(self):
        """Return the sensor readings at the current step (force with optional noise)."""
        fx, fy = self.true_contact_force()
        std = self.config.force_noise_std
        if std > 0.0:
            nx, ny = self._rng.normal(0.0, std, 2)
            fx, fy = fx + float(nx), fy + float(ny)
        q1, q2, qd1, qd2 = self.state
        return Measurement(self.time, (q1, q2), (qd1, qd2), (fx, fy), self.applied_torque)

    def energy(self):
        """Return kinetic + gravitational + elastic wall energy [J] (for conservation tests)."""
        q1, q2, qd1, qd2 = self.state
        x, y = self.arm._kinematics(q1, q2)[:2]
        return (self.arm.kinetic_energy((q1, q2), (qd1, qd2))
                + self.arm.potential_energy((q1, q2)) + self.wall.potential_energy(x, y))
