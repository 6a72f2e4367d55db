"""Reference compensation: rewrites, training signals, residuals, methods, modes, weights."""

from dataclasses import replace
import json

import numpy as np
import pytest

from nnref.core.compensator import (
    CompensatorConfig,
    ReferenceCompensator,
    rewrite_reference,
    rewrite_velocity,
)
from nnref.core.envelope import EnvelopeConfig
from nnref.core.laws.base import impedance_residuals, Sample
from nnref.core.laws.paper import TrainingSignalConfig
from nnref.core.laws.pi import OuterLoop
from nnref.core.model import TwoLinkArm, TwoLinkParameters
from nnref.core.network import NeuralNetwork
from nnref.core.scenarios import scenario, with_factors
from nnref.core.signals import Measurement, ReferencePoint
from nnref.core.simulation import ClosedLoop, simulate

PAPER = CompensatorConfig(method='paper')
NETWORK = CompensatorConfig(method='network')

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
    assert rewrite_velocity(RAW, 0.0, 0.0) == RAW


def test_rewrite_velocity_keeps_phi_f_a_velocity():
    """The nnref rewrite: y_d + phi_p and the x reference velocity + phi_f, in any state."""
    out = rewrite_velocity(RAW, 0.002, -0.03)
    assert out == rewrite_reference(RAW, 0.002, -0.03, in_contact=True)
    assert (out.x, out.vy, out.ax, out.ay) == (RAW.x, RAW.vy, RAW.ax, RAW.ay)


def test_mode_off_returns_raw_reference_and_never_learns():
    """Mode 'off' passes the raw reference through (same object) and touches no weights."""
    comp = ReferenceCompensator(CompensatorConfig(mode='off'))
    before = comp.network.weights()
    for k in range(5):
        out = comp.step(measurement(t=0.005 * k, force=(25.0, 0.0)), RAW, F_D)
        assert out is RAW
    assert comp.network.weights() == before
    assert comp.phi == (0.0, 0.0)


@pytest.mark.parametrize('method', ['network', 'paper'])
def test_mode_frozen_compensates_without_learning(method):
    """Mode 'frozen' applies phi from the fixed weights; mode 'learn' changes the weights."""
    frozen = ReferenceCompensator(CompensatorConfig(mode='frozen', method=method))
    learner = ReferenceCompensator(CompensatorConfig(mode='learn', method=method))
    if method == 'network':
        frozen.law.theta = (0.001, 0.002)  # W2 starts at zero: give frozen a correction
    before = frozen.network.weights()
    for k in range(5):
        m = measurement(t=0.005 * k, force=(25.0, 0.0))
        out = frozen.step(m, RAW, F_D)
        learner.step(m, RAW, F_D)
        phi_p, phi_f = frozen.phi
        assert out == rewrite_reference(RAW, phi_p, phi_f, True)
        assert phi_p != 0.0 and phi_f != 0.0
    assert frozen.network.weights() == before
    assert learner.network.weights() != before


def test_training_signals_match_eqs_19_to_21():
    """Method 'paper': v_p from eq. (18), v_f from eq. (21) in free space, (19) in contact.

    The first step has no previous sample, so no finite-difference acceleration terms; the
    second step adds (error_dot_k - error_dot_{k-1}) / T.
    """
    config = CompensatorConfig(mode='frozen', method='paper',
                               training=TrainingSignalConfig(contact_signal='force_error'))
    t = config.gains
    arm = TwoLinkArm(TwoLinkParameters(link_lengths=config.link_lengths))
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
            assert not comp.in_contact
        assert comp.training_signal == pytest.approx((v_p, v_f), rel=1e-12, abs=1e-12)
        previous = (eps_dot, big_e_dot)


def test_force_rate_contact_signal_is_eq22():
    """contact_signal 'force_rate' uses d(F_d - F_e)/dt by backward difference (eq. 22)."""
    config = CompensatorConfig(mode='frozen', method='paper',
                               training=TrainingSignalConfig(contact_signal='force_rate'))
    comp = ReferenceCompensator(config)
    comp.step(measurement(0.0, force=(10.0, 0.0)), RAW, F_D)
    assert comp.training_signal[1] == 0.0
    comp.step(measurement(0.005, force=(14.0, 0.0)), RAW, F_D)
    assert comp.training_signal[1] == pytest.approx(((F_D - 14.0) - (F_D - 10.0)) / 0.005)


def test_update_trains_the_previous_forward_pass():
    """Step k's training signal updates the weights at step k-1's input, then evaluates u_k."""
    # Far from a real run, phi here leaves the default correction envelope: open it.
    config = CompensatorConfig(method='paper',
                               envelope=EnvelopeConfig(max_correction=(1e9, 1e9),
                                                       max_rate=(1e9, 1e9)))
    comp = ReferenceCompensator(config)
    shadow = NeuralNetwork(config.network)
    s = config.scaling
    arm = TwoLinkArm(TwoLinkParameters(link_lengths=config.link_lengths))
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
    """save_state/load_state restore the exact weights into a fresh compensator."""
    trained = ReferenceCompensator(NETWORK)
    for k in range(10):
        trained.step(measurement(0.005 * k, force=(5.0 + k, 0.0)), RAW, F_D)
    path = tmp_path / 'weights.json'
    trained.save_state(path)
    fresh = ReferenceCompensator(replace(NETWORK, network=replace(trained.config.network,
                                                                  seed=99)))
    assert fresh.network.weights() != trained.network.weights()
    fresh.load_state(path)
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
    comp = ReferenceCompensator(NETWORK)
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
        comp.load_state(path)
    assert comp.network.weights() == before


@pytest.mark.parametrize('method', ['network', 'paper', 'pi'])
def test_compensated_output_bounded_and_finite(method):
    """Over a short closed-loop run phi stays finite and reaches the controller as designed."""
    preset = scenario('compensated')
    r = simulate(with_factors(preset, {'compensator.method': method}), 2.0)
    assert np.isfinite(r.phi).all()
    assert np.abs(r.phi).max() > 0.0
    assert np.array_equal(r.reference[:, 1], r.desired[:, 1] + r.phi[:, 0])
    if method == 'paper':  # eq. (10): a position in free space, a velocity in contact
        phi_vx = np.where(r.contact, r.phi[:, 1], 0.0)
        expected_x = np.where(r.contact, r.desired[:, 0], r.desired[:, 0] + r.phi[:, 1])
        assert np.array_equal(r.reference[:, 0], expected_x)
    else:
        phi_vx = r.phi[:, 1]
        assert np.array_equal(r.reference[:, 0], r.desired[:, 0])
    assert np.array_equal(r.reference[:, 2], r.desired[:, 2] + phi_vx)


def _sample(loop, m, raw, f_d):
    x, y, j11, j12, j21, j22 = loop.plant.arm.kinematics(*m.q)
    k = int(round(m.t / loop.scenario.plant.period))
    return Sample(m.t, k, raw, x, y, j11 * m.qd[0] + j12 * m.qd[1], j21 * m.qd[0] + j22 * m.qd[1],
                  m.force[0], f_d, m.force[0] > loop.scenario.controller.contact_threshold)


def test_residuals_are_the_applied_correction_times_the_gain():
    """With an exact model the residuals are -(K/M) phi_p and -(B/M) phi_f (eqs. 15, 18, 21).

    A frozen correction phi = (2 mm, 0.01 m/s) rides on the nominal cell (no model error, no
    friction): the residual of a step, in free space and in contact, is the applied correction
    times the gain the controller publishes (-0.2 and -1.0 m/s^2), up to what changes inside a
    step (the wall force of an impact changes within the 5 ms; measured: within 3 % in y and
    0.4 % in x in steady contact, 1 % (median) on the approach).
    """
    loop = ClosedLoop(with_factors(scenario('nominal'), {
        'compensator': CompensatorConfig(mode='frozen', method='network')}))
    loop.compensator.law.theta = (0.002, 0.01)
    gains, period = loop.scenario.controller.gains, loop.scenario.plant.period
    previous, rows = None, []
    for _ in range(1000):
        m = loop.plant.measure()
        raw, f_d = loop.task.sample(m.t), loop.task.desired_force(m.t)
        loop.step()
        sample = _sample(loop, m, raw, f_d)
        if previous is not None:
            rows.append((m.t, previous.contact,
                         *impedance_residuals(previous, sample, gains, period)))
        previous = sample
    t, contact, r_p, r_f = (np.array(c) for c in zip(*rows))
    free, steady = ~contact, contact & (t > 0.5)
    assert free.sum() > 10 and steady.sum() > 800
    assert np.median(np.abs(r_p[free] / -0.2 - 1.0)) < 0.01
    assert np.median(np.abs(r_f[free] / -1.0 - 1.0)) < 0.01
    assert np.max(np.abs(r_p[steady] / -0.2 - 1.0)) < 0.03
    assert np.max(np.abs(r_f[steady] / -1.0 - 1.0)) < 0.005


def test_outer_loop_integrates_with_anti_windup():
    """PI: the integral grows with the error, stops at the envelope bound, force in contact."""
    config = CompensatorConfig(method='pi')
    law = OuterLoop(config)
    ki_y, ki_f = config.outer_loop.y_gains[1], config.outer_loop.force_gains[1]
    free = Sample(0.0, 0, RAW, 0.49, RAW.y - 0.001, 0.0, RAW.vy, 0.0, F_D, False)
    touching = Sample(0.005, 1, RAW, 0.50, RAW.y - 0.001, 0.0, RAW.vy, F_D - 2.0, F_D, True)
    law.step(free, learn=True)
    assert law.integrals == (pytest.approx(ki_y * 0.001 * 0.005), 0.0)
    phi = law.step(touching, learn=True)
    assert law.integrals[1] == pytest.approx(ki_f * 2.0 * 0.005)
    assert phi[1] == pytest.approx(config.outer_loop.force_gains[0] * 2.0 + law.integrals[1])
    for _ in range(200000):
        phi = law.step(touching, learn=True)
    assert phi[0] <= config.envelope.max_correction[0] + 1e-9
    assert phi[1] <= config.envelope.max_correction[1] + 1e-9
    assert law.step(free, learn=True)[1] == 0.0  # held, not applied, out of contact


def test_relearn_fallback_passes_through_then_learns_again():
    """A tripped guard: phi = 0 for relearn_delay, then learning again from the initial weights.

    A tracker gain 250 times the default makes the learning diverge (weight norm above 100).
    With max_relearns = 0 the first trip is final (pass-through until restart).
    """
    wild = with_factors(scenario('compensated'),
                        {'compensator.method': 'network',
                         'compensator.learning.tracker_gains': (1.0, 1.0)})
    delay = wild.compensator.envelope.relearn_delay
    r = simulate(wild, 8.0)
    trip = r.outcome.divergence_trips[0]
    # phi returns to zero at the envelope's rate limit (no jump), then stays there
    env = wild.compensator.envelope
    ramp = 0.005 * max(b / rate for b, rate in zip(env.max_correction, env.max_rate))
    paused = (r.t > trip + ramp) & (r.t < trip + delay)
    assert paused.sum() > 150 and np.all(np.abs(r.phi[paused]) < 1e-12)
    assert np.any(r.phi[r.t > trip + delay + 0.05] != 0.0)  # learning again
    loop = ClosedLoop(wild)
    initial = loop.compensator.network.weights()
    while loop.compensator.guard.trip_count == 0:
        loop.step()
    assert loop.compensator.network.weights() == initial  # reset, not pinned at saturation
    final = with_factors(wild, {'compensator.envelope.max_relearns': 0})
    r = simulate(final, 8.0)
    trip = r.outcome.divergence_trips[0]
    assert len(r.outcome.divergence_trips) == 1
    assert np.all(np.abs(r.phi[r.t > trip + ramp]) < 1e-12)


def test_saturated_correction_trips_before_the_cell_is_hurt():
    """A law made unstable by the model (identity D-hat, 3x joint 2's inertia) saturates phi.

    The saturation check trips the guard and the relearn fallback tries again with halved
    gains: the cell keeps its contact and never reaches the protective stop, which it does
    when the check is off (saturation_limit as large as the window).
    """
    cell = with_factors(scenario('compensated'), {'model_kind': 'identity',
                                                 'model_inertia_scale': 0.85,
                                                 'compensator.method': 'network'})
    guarded = simulate(cell, 3.0).outcome
    assert guarded.divergence_trips and guarded.stopped_at is None
    assert guarded.contact_losses == 0
    assert 'saturated' in guarded.divergence_reason
    unguarded = simulate(with_factors(cell, {'compensator.envelope.saturation_limit': 100}),
                         3.0).outcome
    assert unguarded.stopped_at is not None


def test_pause_learning_freezes_the_weights_for_that_many_steps():
    """pause_learning(n): n steps compensate without learning, then learning resumes.

    The first step that learns again learns from a step inside the pause (one whose reference
    was used), never from one before it.
    """
    paused, straight = ReferenceCompensator(), ReferenceCompensator()
    steps = [measurement(t=0.005 * k, force=(25.0 + k, 0.0)) for k in range(12)]
    for m in steps[:4]:
        paused.step(m, RAW, F_D)
        straight.step(m, RAW, F_D)
    assert paused.network.weights() == straight.network.weights()
    paused.pause_learning(3)
    before = paused.network.weights()
    for m in steps[4:7]:
        paused.step(m, RAW, F_D)
        straight.step(m, RAW, F_D)
        assert paused.network.weights() == before
    assert straight.network.weights() != before  # the twin learned meanwhile
    for m in steps[7:]:
        paused.step(m, RAW, F_D)
    assert paused.network.weights() != before
    with pytest.raises(ValueError):
        paused.pause_learning(-1)
