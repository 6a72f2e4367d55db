"""The claims table is written for any run, also one that never settles (real time, short)."""

import dataclasses

from nnref.analysis.metrics import compute_metrics
from nnref.analysis.report import BagReport, format_claims
from nnref.analysis.signals import signals_from_simulation
from nnref.core.scenarios import scenario
from nnref.core.simulation import simulate


def _report(name, duration):
    preset = scenario(name)
    signals = signals_from_simulation(simulate(preset, duration), preset.compensator is not None)
    return BagReport(label=name, path='', truncated=False, recovered=0, note='',
                     signals=signals, metrics=compute_metrics(signals))


def test_unsettled_runs_are_claims_not_met_not_a_crash():
    """Runs that never settle into ±5 % (seen in real time): 'never' and 'not met'."""
    reports = [_report(name, 1.0) for name in ('nominal', 'uncertain', 'compensated')]
    reports = [dataclasses.replace(r, metrics=dataclasses.replace(
        r.metrics, settling_time_5=None, settling_time_2=None,
        force_max_error_after_settling=None)) if r.label != 'uncertain' else r
        for r in reports]
    table = format_claims(reports)
    assert 'never settled into ±5 %' in table
    assert 'inside ±5 % for good from never' in table
    assert table.count('**not met**') >= 3
