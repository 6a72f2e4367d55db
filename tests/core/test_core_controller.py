"""The sealed impedance controller: closed-loop impedance dynamics and its sealed interface."""

import ast
from dataclasses import fields, replace
import inspect
import math

import numpy as np
import pytest

import nnref.core.controller as controller_module
from nnref.core.controller import ControllerConfig, ImpedanceController, NominalModel
from nnref.core.model import TwoLinkArm, TwoLinkParameters
from nnref.core.plant import PlantConfig
from nnref.core.scenarios import Scenario, scenario
from nnref.core.signals import ReferencePoint
from nnref.core.simulation import simulate
from nnref.core.trajectory import TaskConfig
from nnref.core.wall import Wall

PERIOD = 0.005
Y_STEP = 0.02
F_D = 20.0
ARMS = [TwoLinkParameters(), TwoLinkParameters(mass_model='point'),
        TwoLinkParameters(gravity=9.81)]
ARM_IDS = ['rod', 'point', 'rod-gravity']


def free_space_run(arm, duration=1.5):
    """Start at rest at (0.48, 0) with y_d = 0.02 and X'_e = 0.48 held, wall out of reach.

    The controller's nominal model equals the plant's data (exact model) and there is no
    friction; F_d = 20 N, so in free space x should settle at X'_e + F_d / k.
    """
    sc = Scenario('free-space',
                  plant=PlantConfig(arm=arm, wall=Wall(position=2.0)),
                  controller=ControllerConfig(model=NominalModel(rigid_body=arm)),
                  task=TaskConfig(start=(0.48, Y_STEP), environment_estimate=0.48,
                                  amplitude=0.0, desired_force=F_D))
    return simulate(sc, duration)


def zoh_response(e0, rate0, damping, stiffness, offset, n):
    """Return the exact sampled response of e_dd = -(b e_dot + k e + offset) under a ZOH.

    The acceleration a_k = b e_dot_k + k e_k + offset (unit mass) is computed from the sample
    at t_k and held over [t_k, t_k + T]: the double integrator is then integrated exactly.
    """
    e, rate, out = e0, rate0, []
    for _ in range(n):
        out.append(e)
        a = damping * rate + stiffness * e + offset
        e, rate = e + PERIOD * rate - 0.5 * PERIOD * PERIOD * a, rate - PERIOD * a
    return np.array(out)


@pytest.mark.parametrize('arm', ARMS, ids=ARM_IDS)
def test_free_space_y_error_follows_eq18(arm):
    """The y error eps = y_d - y obeys eps_dd + 20 eps_dot + 100 eps = 0 (eq. 18, exact model).

    Analytic (critically damped, omega = 10 rad/s): eps(t) = 0.02 (1 + 10 t) exp(-10 t).
    Tolerance against the continuous solution: 4e-4 m (2 % of the step). The controller
    samples every 5 ms and holds its torque, which acts like a delay of about T/2; the resulting
    deviation is about max|eps_dot| * T / 2 = 0.074 m/s * 2.5 ms = 1.8e-4 m, doubled for margin.
    Against the exact zero-order-hold discretization of the same linear law the only remaining
    difference is that the plant holds the torque, not the acceleration, over a period (its
    nonlinear dynamics change within 5 ms): tolerance 2e-5 m (0.1 % of the step).
    """
    r = free_space_run(arm)
    t = r.t
    eps = r.desired[:, 1] - r.tool[:, 1]
    assert not r.contact.any()
    analytic = Y_STEP * (1.0 + 10.0 * t) * np.exp(-10.0 * t)
    assert np.abs(eps - analytic).max() < 4e-4
    sampled = zoh_response(Y_STEP, 0.0, 20.0, 100.0, 0.0, len(t))
    assert np.abs(eps - sampled).max() < 2e-5
    assert abs(eps[-1]) < 1e-5


@pytest.mark.parametrize('arm', ARMS, ids=ARM_IDS)
def test_free_space_x_settles_at_estimate_plus_force_over_stiffness(arm):
    """E = X'_e - x obeys m E_dd + b E_dot + k E = -F_d in free space (eq. 10, phi_f = 0).

    With m = 1, b = 100, k = 2500 (critically damped, omega = 50 rad/s) and E(0) = 0:
    E(t) = -(F_d / k) (1 - (1 + 50 t) exp(-50 t)), so x -> X'_e + F_d / k = 0.488 m.
    Tolerance against the continuous solution 8e-4 m: the T/2 delay estimate
    max|E_dot| * T / 2 = 0.147 m/s * 2.5 ms = 3.7e-4 m, doubled. Against the exact ZOH
    discretization: 2e-5 m (nonlinear dynamics within a period, as for y).
    """
    r = free_space_run(arm)
    t = r.t
    big_e = r.desired[:, 0] - r.tool[:, 0]
    k = ImpedanceController().config.gains.free_space_stiffness
    analytic = -(F_D / k) * (1.0 - (1.0 + 50.0 * t) * np.exp(-50.0 * t))
    assert np.abs(big_e - analytic).max() < 8e-4
    sampled = zoh_response(0.0, 0.0, 100.0, k, F_D, len(t))
    assert np.abs(big_e - sampled).max() < 2e-5
    assert abs(r.tool[-1, 0] - (0.48 + F_D / k)) < 1e-6


def test_contact_steady_state_force_equals_desired():
    """Exact model, wall at 0.5 m, X'_e = 0.505 m inside it, no y motion: F_e -> F_d (eq. 17).

    K = 0 in contact, so at rest F_e = F_d whatever the wall stiffness and X'_e error (eq. 6).
    """
    sc = replace(scenario('nominal'), task=TaskConfig(amplitude=0.0))
    r = simulate(sc, 3.0)
    assert r.contact[-200:].all()
    assert np.abs(r.force[-200:, 0] - F_D).max() < 1e-6
    wall = sc.plant.wall
    assert abs(r.tool[-1, 0] - (wall.position + F_D / wall.stiffness)) < 1e-9


def test_contact_force_tracks_while_sliding_nominal():
    """Nominal scenario (sliding along the flat wall): |F_e - F_d| small after the transient."""
    r = simulate(scenario('nominal'), 3.0)
    late = r.t > 1.0
    assert r.contact[late].all()
    assert np.abs(r.force[late, 0] - F_D).max() < 0.05


def test_contact_law_is_eq10_in_joint_space():
    """One compute() equals J^T (D* V + h* + F_e) built explicitly with D* = J^-T D J^-1 (eq. 8).

    The check is made at a generic state, with F_x above the contact threshold (contact law)
    and below it (free-space law).
    """
    arm_params = TwoLinkParameters(gravity=9.81)
    ctrl = ImpedanceController(ControllerConfig(model=NominalModel(rigid_body=arm_params),
                                                torque_limit=(1e6, 1e6)))
    arm = TwoLinkArm(arm_params)
    q, qd = np.array([0.3, 1.4]), np.array([0.7, -1.1])
    ref = ReferencePoint(x=0.51, y=0.12, vx=0.05, vy=-0.2, ax=0.3, ay=-0.4)
    g = ctrl.config.gains
    j, jd = arm.jacobian(q), arm.jacobian_dot(q, qd)
    pos, vel = arm.forward_kinematics(q), arm.jacobian(q) @ qd
    d_star = np.linalg.inv(j).T @ arm.mass_matrix(q) @ np.linalg.inv(j)
    h_star = np.linalg.inv(j).T @ arm.bias(q, qd) - d_star @ jd @ np.linalg.solve(j, vel)
    v_p = ref.ay + (g.position_damping * (ref.vy - vel[1])
                    + g.position_stiffness * (ref.y - pos[1])) / g.position_mass
    for fx, contact in ((7.0, True), (0.2, False)):
        force = np.array([fx, -1.5])
        if contact:
            v_f = ref.ax + (F_D - fx + g.force_damping * (ref.vx - vel[0])) / g.force_mass
        else:
            v_f = ref.ax + (F_D + g.force_damping * (ref.vx - vel[0])
                            + g.free_space_stiffness * (ref.x - pos[0])) / g.force_mass
        f_cart = d_star @ np.array([v_f, v_p]) + h_star + force
        expected = j.T @ f_cart
        tau = ctrl.compute(tuple(q), tuple(qd), (fx, -1.5), ref, F_D)
        assert ctrl.in_contact == contact
        assert np.abs(np.array(tau) - expected).max() < 1e-9


def test_diagonal_model_uses_constant_inertia_and_no_bias():
    """The 'unknown model' controller uses D-hat = diag(inertia), h-hat = 0."""
    model = NominalModel(kind='diagonal', inertia=(1.0, 0.3))
    ctrl = ImpedanceController(ControllerConfig(model=model, torque_limit=(1e6, 1e6)))
    exact = ImpedanceController(ControllerConfig(torque_limit=(1e6, 1e6)))
    q, qd = (0.2, 1.9), (0.0, 0.0)
    ref = ReferencePoint(x=0.45, y=0.0)
    # At rest with zero force, tau = D-hat J^-1 V (no bias terms either way at qd = 0).
    arm = TwoLinkArm()
    tau_exact = np.array(exact.compute(q, qd, (0.0, 0.0), ref, 0.0))
    qdd = np.linalg.solve(arm.mass_matrix(q), tau_exact)
    tau_diag = np.array(ctrl.compute(q, qd, (0.0, 0.0), ref, 0.0))
    assert np.abs(tau_diag - np.diag([1.0, 0.3]) @ qdd).max() < 1e-9


def test_torque_limit_saturates_and_flags():
    """A huge error saturates each joint at its torque limit and sets ``saturated``."""
    ctrl = ImpedanceController(ControllerConfig(torque_limit=(5.0, 3.0)))
    tau = ctrl.compute((0.2, 1.9), (0.0, 0.0), (0.0, 0.0), ReferencePoint(x=0.1, y=0.5), 20.0)
    assert ctrl.saturated
    assert abs(tau[0]) == 5.0 and abs(tau[1]) == 3.0
    ctrl.compute((0.2, 1.9), (0.0, 0.0), (0.0, 0.0), ReferencePoint(x=0.3, y=0.3), 0.0)


def test_compute_signature_is_sealed():
    """compute() takes exactly (q, qd, force, reference, desired_force), nothing else."""
    params = list(inspect.signature(ImpedanceController.compute).parameters)
    assert params == ['self', 'q', 'qd', 'force', 'reference', 'desired_force']
    init = list(inspect.signature(ImpedanceController.__init__).parameters)
    assert init == ['self', 'config']


def test_controller_module_imports_no_network_or_compensator():
    """nnref.core.controller imports nothing from the network or compensator (nor rclpy)."""
    source = inspect.getsource(controller_module)
    imported = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            imported.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            imported.add(node.module or '')
    assert imported, 'the AST walk found no imports at all'
    for name in imported:
        assert 'network' not in name and 'compensator' not in name, name
        assert not name.startswith('rclpy'), name
    for forbidden in ('NeuralNetwork', 'ReferenceCompensator', 'phi'):
        assert forbidden not in {n.id for n in ast.walk(ast.parse(source))
                                 if isinstance(n, ast.Name)}


def test_controller_config_has_no_network_hook():
    """No field of the controller's configuration can carry a network or a callback."""
    for cls in (ControllerConfig, NominalModel, type(ControllerConfig().gains)):
        for f in fields(cls):
            assert 'network' not in f.name and 'compensat' not in f.name and 'hook' not in f.name
            value = getattr(cls(), f.name)
            assert not callable(value) or isinstance(value, type), f.name
    assert math.isfinite(ControllerConfig().contact_threshold)
