"""The results table in README.md is what the code computes now (generated, not pasted)."""

import pathlib

from nnref.analysis.metrics import compute_metrics
from nnref.analysis.report import BagReport, format_claims, format_markdown
from nnref.analysis.signals import signals_from_simulation
from nnref.core.scenarios import scenario
from nnref.core.simulation import simulate
from nnref.lockstep.spec import DEMO_SCENARIOS

ROOT = pathlib.Path(__file__).resolve().parents[1]


def _published(name):
    readme = (ROOT / 'README.md').read_text(encoding='utf-8')
    block = readme.split(f'<!-- {name}:begin', 1)[1].split('-->', 1)[1]
    return block.split(f'<!-- {name}:end -->', 1)[0].strip()


def test_readme_tables_equal_a_fresh_computation():
    """The published metrics and claims tables equal a fresh computation.

    Lockstep bags equal the core simulation (tests/test_demo.py checks that to 1e-9), so the
    core recomputes both tables exactly.
    """
    reports = []
    for name in DEMO_SCENARIOS:
        preset = scenario(name)
        signals = signals_from_simulation(simulate(preset, 5.0), preset.compensator is not None)
        reports.append(BagReport(label=name, path='', truncated=False, recovered=0, note='',
                                 signals=signals, metrics=compute_metrics(signals)))
    assert _published('results') == format_markdown(reports).strip()
    assert _published('claims') == format_claims(reports).strip()


def test_published_figures_exist():
    """The README's figures are in docs/figures/."""
    for name in ('force_tracking', 'x_position', 'y_tracking', 'nn_correction_force',
                 'nn_correction_position'):
        for sub in ('', 'harsh'):
            assert (ROOT / 'docs' / 'figures' / sub / f'{name}.png').stat().st_size > 10_000
