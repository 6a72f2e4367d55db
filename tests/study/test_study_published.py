"""The study table in README.md is what the code computes now (generated, not pasted).

The whole suite takes minutes; this recomputes two of its conditions (the compensated preset
and the harsh one, 5 seeds each) and checks the rest of the table's shape.
"""

import pytest
from study_helpers import ROOT

from nnref.study.measures import run_simulation
from nnref.study.plan import plan_runs, unique_simulations
from nnref.study.publish import FIGURES_DIR, published_block
from nnref.study.report import assemble, verdict_table
from nnref.study.runner import SerialExecutor
from nnref.study.spec import load_spec

RECOMPUTED = ('base', 'harsh')


@pytest.mark.slow
@pytest.mark.timeout(300)
def test_readme_study_table_equals_a_fresh_computation():
    """Rows of two conditions recomputed; every condition of the spec listed, in order."""
    spec_path, table = published_block((ROOT / 'README.md').read_text(encoding='utf-8'))
    assert spec_path == 'config/studies/robustness.yaml'
    spec = load_spec(ROOT / spec_path)
    lines = table.splitlines()
    names = [line.split('|')[1].strip() for line in lines[2:]]
    assert names == [c.name for c in spec.conditions]
    part = spec.only(RECOMPUTED)
    runs = plan_runs(part)
    tasks, keys = unique_simulations(runs)
    with SerialExecutor() as executor:
        results = executor.map(run_simulation, tasks)
    fresh = verdict_table(part, assemble(part, runs, keys, results)).splitlines()
    assert lines[:2] == fresh[:2]
    published = {line.split('|')[1].strip(): line for line in lines[2:]}
    for line in fresh[2:]:
        assert published[line.split('|')[1].strip()] == line


def test_published_study_figures_exist():
    """The README's study figures are in docs/figures/study/."""
    assert (ROOT / FIGURES_DIR / 'overview.png').stat().st_size > 10_000
    readme = (ROOT / 'README.md').read_text(encoding='utf-8')
    for name in ('overview.png', 'map_wall_stiffness.png'):
        assert f'{FIGURES_DIR}/{name}' in readme
        assert (ROOT / FIGURES_DIR / name).exists()
