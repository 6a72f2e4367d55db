"""Two-link dynamics and kinematics cross-checked against Pinocchio (eqs. 1-3)."""

import numpy as np
import pinocchio as pin
import pytest

from nnref.core.model import TwoLinkArm, TwoLinkParameters

TOL = 1e-10
N_STATES = 200

PARAMS = [
    TwoLinkParameters(),
    TwoLinkParameters(mass_model='point'),
    TwoLinkParameters(gravity=9.81),
    TwoLinkParameters(link_lengths=(0.3, 0.55), link_masses=(2.5, 7.0), mass_model='point',
                      gravity=9.81),
    TwoLinkParameters(link_lengths=(0.45, 0.25), link_masses=(4.0, 1.5), mass_model='rod',
                      gravity=3.7),
]
IDS = ['rod', 'point', 'rod-gravity', 'point-gravity-asym', 'rod-gravity-asym']


def pinocchio_model(params):
    """Build the same planar arm in Pinocchio: two revolute-Z joints, frame at the tool tip."""
    (l1, l2), (m1, m2) = params.link_lengths, params.link_masses
    model = pin.Model()
    placements = [pin.SE3.Identity(), pin.SE3(np.eye(3), np.array([l1, 0.0, 0.0]))]
    parent = 0
    for i, (length, mass) in enumerate(((l1, m1), (l2, m2))):
        joint = model.addJoint(parent, pin.JointModelRZ(), placements[i], f'joint{i + 1}')
        if params.mass_model == 'rod':
            com = np.array([0.5 * length, 0.0, 0.0])
            # Only Izz matters for planar motion about z; Ixx, Iyy are arbitrary small values.
            rot = np.diag([1e-4, mass * length * length / 12.0, mass * length * length / 12.0])
        else:
            com = np.array([length, 0.0, 0.0])
            rot = np.zeros((3, 3))
        model.appendBodyToJoint(joint, pin.Inertia(mass, com, rot), pin.SE3.Identity())
        parent = joint
    model.addFrame(pin.Frame('tool', parent, 0, pin.SE3(np.eye(3), np.array([l2, 0.0, 0.0])),
                             pin.FrameType.OP_FRAME))
    model.gravity.linear = np.array([0.0, -params.gravity, 0.0])
    return model


def random_states(seed, n=N_STATES):
    """Yield (q, qd, tau) drawn over a wide range, including fast motion."""
    rng = np.random.default_rng(seed)
    for _ in range(n):
        yield (rng.uniform(-np.pi, np.pi, 2), rng.uniform(-6.0, 6.0, 2),
               rng.uniform(-50.0, 50.0, 2))


@pytest.fixture(params=PARAMS, ids=IDS)
def arms(request):
    """Return (TwoLinkArm, pinocchio Model, pinocchio Data) for one parameter set."""
    model = pinocchio_model(request.param)
    return TwoLinkArm(request.param), model, model.createData()


def test_mass_matrix_matches_crba(arms):
    """D(q) of eq. (1) equals Pinocchio's CRBA mass matrix."""
    arm, model, data = arms
    worst = 0.0
    for q, _, _ in random_states(1):
        m = pin.crba(model, data, q)
        m = np.triu(m) + np.triu(m, 1).T
        d = arm.mass_matrix(q)
        assert np.allclose(d, d.T, rtol=0.0, atol=0.0)
        worst = max(worst, np.abs(d - m).max())
    assert worst < TOL


def test_coriolis_and_gravity_match_rnea(arms):
    """C(q, qd) qd, G(q) and h of eqs. (1)-(2) equal Pinocchio's RNEA terms."""
    arm, model, data = arms
    zero = np.zeros(2)
    for q, qd, _ in random_states(2):
        g = pin.computeGeneralizedGravity(model, data, q)
        c = pin.rnea(model, data, q, qd, zero) - g
        assert np.abs(arm.coriolis(q, qd) - c).max() < TOL
        assert np.abs(arm.gravity(q) - g).max() < TOL
        assert np.abs(arm.bias(q, qd) - (c + g)).max() < TOL
        assert np.abs(arm.bias(q, qd) - pin.nonLinearEffects(model, data, q, qd)).max() < TOL


def test_forward_dynamics_matches_aba(arms):
    """Solving D qdd = tau - h (eq. 2) gives Pinocchio's ABA acceleration."""
    arm, model, data = arms
    for q, qd, tau in random_states(3):
        qdd = np.linalg.solve(arm.mass_matrix(q), tau - arm.bias(q, qd))
        assert np.abs(qdd - pin.aba(model, data, q, qd, tau)).max() < TOL


def test_forward_kinematics_and_jacobian_match_tool_frame(arms):
    """X(q) and J(q) equal the placement and world-aligned Jacobian of the tool-tip frame."""
    arm, model, data = arms
    tool = model.getFrameId('tool')
    for q, _, _ in random_states(4):
        pin.forwardKinematics(model, data, q)
        pin.updateFramePlacements(model, data)
        p = data.oMf[tool].translation
        assert np.abs(arm.forward_kinematics(q) - p[:2]).max() < TOL
        assert abs(p[2]) < TOL
        pin.computeJointJacobians(model, data, q)
        jac = pin.getFrameJacobian(model, data, tool, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        assert np.abs(arm.jacobian(q) - jac[:2, :]).max() < TOL


def test_jacobian_dot_matches_finite_differences():
    """Jdot(q, qd) equals the central difference of J(q + qd t) in t, and Jdot qd agrees."""
    arm = TwoLinkArm(TwoLinkParameters(link_lengths=(0.35, 0.5)))
    dt = 1e-6
    for q, qd, _ in random_states(5, 50):
        numeric = (arm.jacobian(q + qd * dt) - arm.jacobian(q - qd * dt)) / (2.0 * dt)
        jdot = arm.jacobian_dot(q, qd)
        assert np.abs(jdot - numeric).max() < 1e-7 * (1.0 + np.abs(numeric).max())
        assert np.allclose(arm.jdot_qd(*q, *qd), jdot @ qd, rtol=0.0, atol=1e-12)


def test_jacobian_matches_finite_differences_of_kinematics():
    """J(q) equals the central difference of forward_kinematics (independent of Pinocchio)."""
    arm = TwoLinkArm()
    h = 1e-6
    for q, _, _ in random_states(6, 50):
        numeric = np.column_stack([
            (arm.forward_kinematics(q + h * e) - arm.forward_kinematics(q - h * e)) / (2 * h)
            for e in np.eye(2)])
        assert np.abs(arm.jacobian(q) - numeric).max() < 1e-8


def test_energies_match_pinocchio(arms):
    """Kinetic and potential energy equal Pinocchio's (potential up to a constant: y = 0)."""
    arm, model, data = arms
    for q, qd, _ in random_states(7, 50):
        assert abs(arm.kinetic_energy(q, qd) - pin.computeKineticEnergy(model, data, q, qd)) < TOL
        assert abs(arm.potential_energy(q) - pin.computePotentialEnergy(model, data, q)) < TOL


def test_inverse_kinematics_round_trip():
    """inverse_kinematics places the tool where asked, on the requested elbow side."""
    arm = TwoLinkArm()
    rng = np.random.default_rng(8)
    for _ in range(100):
        r = rng.uniform(0.05, 0.79)
        a = rng.uniform(-np.pi, np.pi)
        target = np.array([r * np.cos(a), r * np.sin(a)])
        for elbow in (1.0, -1.0):
            q = arm.inverse_kinematics(*target, elbow=elbow)
            assert np.abs(arm.forward_kinematics(q) - target).max() < 1e-12
            assert np.sign(q[1]) == elbow
    with pytest.raises(ValueError, match='reachable'):
        arm.inverse_kinematics(0.9, 0.0)
