"""Metrics on synthetic series with known answers."""

from conftest import DT, step_response, write_run
import numpy as np
import pytest

from nnref.analysis.metrics import band_times, contact_losses, first_crossing
from nnref.analysis.report import analyze_bag


def _last_exit(zeta, omega, tolerance, fd=20.0, t_contact=0.13, t_end=3.0):
    fine = np.arange(t_contact, t_end, 1e-6)
    outside = np.abs(step_response(fine, zeta=zeta, omega=omega) - fd) > tolerance * fd
    return fine[np.flatnonzero(outside)[-1]]


def test_second_order_step_response(step_bag):
    """Overshoot, settling and errors of a known step response (zeta 0.3, omega 30 rad/s)."""
    zeta, omega = 0.3, 30.0
    m = analyze_bag(step_bag).metrics
    expected_overshoot = 100 * np.exp(-zeta * np.pi / np.sqrt(1 - zeta ** 2))
    assert m.desired_force == 20.0
    assert m.overshoot_percent == pytest.approx(expected_overshoot, abs=0.3)
    assert m.peak_time == pytest.approx(0.13 + np.pi / (omega * np.sqrt(1 - zeta ** 2)),
                                        abs=DT)
    # second order: zero slope at contact, 0.5 N is passed where 10 w^2 tau^2 ~ 0.5
    t = np.arange(0, 601) * DT
    fine = np.arange(0.13, 0.2, 1e-6)
    crossing = fine[np.argmax(step_response(fine) > 0.5)]
    assert m.first_contact_time == pytest.approx(t[np.searchsorted(t, crossing)])
    assert 0.13 + np.sqrt(0.05) / omega < m.first_contact_time < crossing + DT
    for tolerance, settled, stays in ((0.05, m.settling_time_5, m.stays_5),
                                      (0.02, m.settling_time_2, m.stays_2)):
        exit_time = _last_exit(zeta, omega, tolerance)
        assert exit_time < settled <= exit_time + DT + 1e-9
        assert stays is False  # the oscillation enters the band and leaves it again
        # envelope bound: settled no later than ln(1 / (tol sqrt(1 - zeta^2))) / (zeta omega)
        bound = 0.13 + np.log(1 / (tolerance * np.sqrt(1 - zeta ** 2))) / (zeta * omega)
        assert settled <= bound + DT
    assert m.settling_time_2 > m.settling_time_5
    assert m.force_max_error_after_settling <= 0.05 * 20.0 + 1e-9
    assert m.force_max_error_last_second < 1e-3
    assert m.contact_losses == 0
    assert m.y_rms_error == pytest.approx(0.001, abs=1e-9)
    assert m.y_max_error == pytest.approx(0.001, abs=1e-9)
    assert m.y_rms_error_after_0_5 == pytest.approx(0.001, abs=1e-9)
    assert m.phi_f_range == pytest.approx((0.0, 0.01 * np.sin(t[314])))  # t[314] ~ pi / 2
    assert m.phi_p_range == pytest.approx((-0.02, -0.02 * np.cos(t[-1])))
    assert m.duration == pytest.approx(t[-1])


def test_hand_built_series(tmp_path):
    """Contact losses, never settling and missing topics on a series built by hand."""
    fx = np.array([0, 0, 1, 25, 0.2, 21, 20.3, 0.1, 19.9, 30.0])
    t = np.arange(len(fx)) * DT
    path = tmp_path / 'hand.mcap'
    write_run(path, t, fx)
    m = analyze_bag(path).metrics
    assert m.first_contact_time == pytest.approx(2 * DT)
    assert m.peak_force == 30.0
    assert m.overshoot_percent == pytest.approx(50.0)
    assert m.contact_losses == 2
    assert m.band_entry_5 == pytest.approx(5 * DT)  # 21 N is inside +-5 %
    assert m.settling_time_5 is None and m.stays_5 is False
    assert m.band_entry_2 == pytest.approx(6 * DT)  # 20.3 N inside +-2 %, 21 N is not
    assert m.force_rms_error_after_settling is None
    assert m.y_rms_error is None and m.phi_f_range is None and m.phi_p_range is None


def test_helpers():
    """The pure helpers on tiny arrays."""
    t = np.arange(6) * 1.0
    assert first_crossing(t, [0, 0, 0.6, 0.4, 1, 1], 0.5) == (2.0, 2)
    assert first_crossing(t, np.zeros(6), 0.5) == (None, None)
    assert band_times(t, [0, 10, 9, 10, 10, 10], 10.0, 0.05) == (1.0, 3.0)
    assert band_times(t, [10, 10, 10, 10, 10, 10], 10.0, 0.05) == (0.0, 0.0)
    assert band_times(t, [0, 0, 0, 0, 0, 0], 10.0, 0.05) == (None, None)
    assert contact_losses(np.array([0, 1, 0, 1, 0, 1]), 0.5, 1) == 2
    assert contact_losses(np.zeros(6), 0.5, None) == 0
