"""Reference compensation: rewrite_reference, training signals, modes, weight files."""

from dataclasses import replace
import json

import numpy as np
import pytest

from nnref.core.compensator import (
    CompensatorConfig,
    ReferenceCompensator,
    rewrite_reference,
    TrainingSignalConfig,
)
from nnref.core.envelope import EnvelopeConfig
from nnref.core.model import TwoLinkArm
from nnref.core.network import NeuralNetwork
from nnref.core.scenarios import scenario
from nnref.core.signals import Measurement, ReferencePoint
from nnref.core.simulation import simulate

RAW = ReferencePoint(x=0.505, y=0.03, vx=0.01, vy=0.15, ax=-0.2, ay=-0.3)
F_D = 20.0


def measurement(t=0.0, q=(0.2, 1.9), qd=(0.3, -0.4), force=(0.0, 0.0)):
    """Return a Measurement with the given joint state and force."""
    return Measurement(t, q, qd, force)


def test_rewrite_reference_contact_shifts_y_and_x_velocity():
    """In contact: y_d + phi_p and X'_e velocity + phi_f; everything else unchanged (eq. 10)."""
    out = rewrite_reference(RAW, 0.002, -0.03, in_contact=True)
    assert out.y == RAW.y + 0.002
    assert out.vx == RAW.vx - 0.03
    assert (out.x, out.vy, out.ax, out.ay) == (RAW.x, RAW.vy, RAW.ax, RAW.ay)
    assert RAW.y == 0.03 and RAW.vx == 0.01  # the raw reference is not modified


def test_rewrite_reference_free_space_shifts_y_and_x_position():
    """In free space: y_d + phi_p and X'_e position + phi_f; velocities unchanged (eq. 10)."""
    out = rewrite_reference(RAW, -0.001, 0.004, in_contact=False)
    assert out.y == RAW.y - 0.001
    assert out.x == RAW.x + 0.004
    assert (out.vx, out.vy, out.ax, out.ay) == (RAW.vx, RAW.vy, RAW.ax, RAW.ay)


def test_rewrite_reference_with_zero_phi_is_identity():
    """A zero phi hands the controller the raw reference values."""
    assert rewrite_reference(RAW, 0.0, 0.0, True) == RAW
    assert rewrite_reference(RAW, 0.0, 0.0, False) == RAW


def test_mode_off_returns_raw_reference_and_never_learns():
    """Mode 'off' passes the raw reference through (same object) and touches no weights."""
    comp = ReferenceCompensator(CompensatorConfig(mode='off'))
    before = comp.network.weights()
    for k in range(5):
        out = comp.step(measurement(t=0.005 * k, force=(25.0, 0.0)), RAW, F_D)
        assert out is RAW
    assert comp.network.weights() == before
    assert comp.phi == (0.0, 0.0)


def test_mode_frozen_compensates_without_learning():
    """Mode 'frozen' applies phi from the fixed weights; mode 'learn' changes the weights."""
    frozen = ReferenceCompensator(CompensatorConfig(mode='frozen'))
    learner = ReferenceCompensator(CompensatorConfig(mode='learn'))
    before = frozen.network.weights()
    for k in range(5):
        m = measurement(t=0.005 * k, force=(25.0, 0.0))
        out = frozen.step(m, RAW, F_D)
        learner.step(m, RAW, F_D)
        phi_p, phi_f = frozen.phi
        assert out == rewrite_reference(RAW, phi_p, phi_f, True)
        assert phi_p != 0.0
    assert frozen.network.weights() == before
    assert learner.network.weights() != before


def test_training_signals_match_eqs_19_to_21():
    """v_p from eq. (18), v_f from eq. (21) in free space and eq. (19) in contact.

    The free-space v_f is multiplied by ``free_space_scale`` (phi_f acts through k there).

    The first step has no previous sample, so no finite-difference acceleration terms; the
    second step adds (error_dot_k - error_dot_{k-1}) / T.
    """
    config = CompensatorConfig(mode='frozen',
                               training=TrainingSignalConfig(contact_signal='force_error'))
    t = config.training
    arm = TwoLinkArm(config.kinematics)
    comp = ReferenceCompensator(config)
    states = [((0.2, 1.9), (0.3, -0.4), (0.1, 0.0)), ((0.21, 1.89), (0.25, -0.3), (0.2, 0.0)),
              ((0.22, 1.88), (0.2, -0.2), (12.0, 0.3))]
    previous = None
    for k, (q, qd, force) in enumerate(states):
        comp.step(measurement(0.005 * k, q, qd, force), RAW, F_D)
        pos, vel = arm.forward_kinematics(q), arm.jacobian(q) @ qd
        eps, eps_dot = RAW.y - pos[1], RAW.vy - vel[1]
        big_e, big_e_dot = RAW.x - pos[0], RAW.vx - vel[0]
        v_p = (t.position_damping * eps_dot + t.position_stiffness * eps) / t.position_mass
        if previous is not None:
            v_p += (eps_dot - previous[0]) / config.period
        if force[0] > config.contact_threshold:
            v_f = F_D - force[0]
            assert comp.in_contact
        else:
            v_f = (t.force_damping * big_e_dot + t.free_space_stiffness * big_e + F_D)
            v_f /= t.force_mass
            if previous is not None:
                v_f += (big_e_dot - previous[1]) / config.period
            v_f *= t.free_space_scale
            assert not comp.in_contact
        assert comp.training_signal == pytest.approx((v_p, v_f), rel=1e-12, abs=1e-12)
        previous = (eps_dot, big_e_dot)


def test_default_contact_signal_is_eq19_plus_rate_gain_times_eq22():
    """The default 'force_pd' signal is (F_d - F_e) + rate_gain d(F_d - F_e)/dt."""
    config = CompensatorConfig(mode='frozen')
    assert config.training.contact_signal == 'force_pd'
    comp = ReferenceCompensator(config)
    comp.step(measurement(0.0, force=(10.0, 0.0)), RAW, F_D)
    assert comp.training_signal[1] == F_D - 10.0
    comp.step(measurement(0.005, force=(14.0, 0.0)), RAW, F_D)
    rate = ((F_D - 14.0) - (F_D - 10.0)) / 0.005
    expected = (F_D - 14.0) + config.training.rate_gain * rate
    assert comp.training_signal[1] == pytest.approx(expected, rel=1e-12)


def test_force_rate_contact_signal_is_eq22():
    """contact_signal 'force_rate' uses d(F_d - F_e)/dt by backward difference (eq. 22)."""
    config = CompensatorConfig(mode='frozen',
                               training=TrainingSignalConfig(contact_signal='force_rate'))
    comp = ReferenceCompensator(config)
    comp.step(measurement(0.0, force=(10.0, 0.0)), RAW, F_D)
    assert comp.training_signal[1] == 0.0
    comp.step(measurement(0.005, force=(14.0, 0.0)), RAW, F_D)
    assert comp.training_signal[1] == pytest.approx(((F_D - 14.0) - (F_D - 10.0)) / 0.005)


def test_update_trains_the_previous_forward_pass():
    """Step k's training signal updates the weights at step k-1's input, then evaluates u_k."""
    # Far from a real run, phi here leaves the default correction envelope: open it.
    config = CompensatorConfig(envelope=EnvelopeConfig(max_correction=(1e9, 1e9),
                                                       max_rate=(1e9, 1e9)))
    comp = ReferenceCompensator(config)
    shadow = NeuralNetwork(config.network)
    s = config.scaling
    arm = TwoLinkArm(config.kinematics)
    inputs = []
    for k, fx in enumerate((0.0, 3.0, 22.0, 18.0)):
        q, qd = (0.2 + 0.01 * k, 1.9 - 0.01 * k), (0.3, -0.4)
        raw = replace(RAW, y=RAW.y + 0.001 * k)
        comp.step(measurement(0.005 * k, q, qd, (fx, 0.0)), raw, F_D)
        pos, vel = arm.forward_kinematics(q), arm.jacobian(q) @ qd
        u = (raw.y / s.position, raw.vy / s.velocity, raw.ay / s.acceleration,
             (F_D - fx) / s.force, (raw.y - pos[1]) / s.error, (raw.vy - vel[1]) / s.error_rate)
        if inputs:
            shadow.update(comp.training_signal)
        inputs.append(u)
        phi = shadow.forward(u)
        assert comp.phi == pytest.approx(tuple(phi), rel=1e-12, abs=1e-15)
    for mine, theirs in zip(comp.network.weights(), shadow.weights()):
        assert np.allclose(mine, theirs, rtol=1e-12, atol=1e-15)


def test_weights_save_load_round_trip(tmp_path):
    """save_weights/load_weights restore the exact weights into a fresh compensator."""
    trained = ReferenceCompensator()
    for k in range(10):
        trained.step(measurement(0.005 * k, force=(5.0 + k, 0.0)), RAW, F_D)
    path = tmp_path / 'weights.json'
    trained.save_weights(path)
    fresh = ReferenceCompensator(CompensatorConfig(network=replace(trained.config.network,
                                                                   seed=99)))
    assert fresh.network.weights() != trained.network.weights()
    fresh.load_weights(path)
    assert fresh.network.weights() == trained.network.weights()
    data = json.loads(path.read_text(encoding='utf-8'))
    assert data['format'] == 'nnref-weights-1' and data['hidden'] == 6


def _write(tmp_path, name, text):
    path = tmp_path / name
    path.write_text(text, encoding='utf-8')
    return path


@pytest.mark.parametrize('content', [
    None,  # missing file
    'not json {',
    '{"w1": [[1.0]]}',
    '[1, 2, 3]',
    '{"w1": [[1.0, 2.0]], "w2": [[1.0]]}',
    '{"w1": 5, "w2": 6}',
    '{"w1": [1.0, 2.0], "w2": [3.0]}',
    '{"w1": [["a"]], "w2": [[1.0]]}',
    '{"w1": [[[1.0]]], "w2": [[1.0]]}',
    '{"w1": {"a": 1}, "w2": {"b": 2}}',
    'NAN_WEIGHTS',
], ids=['missing', 'bad-json', 'no-w2', 'list', 'shape', 'scalars', 'flat-rows', 'string',
        'nested', 'dicts', 'nan'])
def test_load_weights_rejects_bad_files(tmp_path, content):
    """Every malformed weight file raises ValueError and leaves the weights untouched."""
    comp = ReferenceCompensator()
    before = comp.network.weights()
    if content is None:
        path = tmp_path / 'missing.json'
    elif content == 'NAN_WEIGHTS':
        w1, w2 = comp.network.weights()
        w1[0][0] = float('nan')
        path = _write(tmp_path, 'nan.json', json.dumps({'w1': w1, 'w2': w2}))
    else:
        path = _write(tmp_path, 'bad.json', content)
    with pytest.raises(ValueError):
        comp.load_weights(path)
    assert comp.network.weights() == before


def test_compensated_output_bounded_and_finite():
    """Over a short closed-loop run phi stays finite (no blow-up of the online learning)."""
    r = simulate(scenario('compensated'), 2.0)
    assert np.isfinite(r.phi).all()
    assert np.abs(r.phi).max() > 0.0
    assert np.array_equal(r.reference[:, 2], r.desired[:, 2] + np.where(r.contact, r.phi[:, 1],
                                                                        0.0))


def test_pause_learning_freezes_the_weights_for_that_many_steps():
    """pause_learning(n): n steps compensate with fixed weights, then learning resumes.

    The first update after the pause judges the output of a step inside the pause (a step
    whose reference was used), never one from before it; the finite differences restart.
    """
    paused, straight = ReferenceCompensator(), ReferenceCompensator()
    for k in range(4):
        m = measurement(t=0.005 * k, force=(25.0 + k, 0.0))
        paused.step(m, RAW, F_D)
        straight.step(m, RAW, F_D)
    assert paused.network.weights() == straight.network.weights()
    paused.pause_learning(3)
    before = paused.network.weights()
    for k in range(4, 7):
        paused.step(measurement(t=0.005 * k, force=(25.0 + k, 0.0)), RAW, F_D)
        assert paused.network.weights() == before
        assert paused.phi != (0.0, 0.0)  # it still compensates
    paused.step(measurement(t=0.035, force=(32.0, 0.0)), RAW, F_D)
    assert paused.network.weights() != before
    with pytest.raises(ValueError):
        paused.pause_learning(-1)
