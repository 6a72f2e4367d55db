"""The learned policy on the standard suite: the comparison spec and its published table."""

import pathlib

import pytest
import yaml

from nnref.core.laws.policy import load_policy
from nnref.gym.cli import COMPARISON_SPEC, FIGURE, published_block, PUBLISHED_POLICY
from nnref.study.cli import main as study
from nnref.study.spec import load_spec

ROOT = pathlib.Path(__file__).resolve().parents[2]
RECOMPUTED = ('base',)


def _raw(path):
    return yaml.safe_load((ROOT / path).read_text(encoding='utf-8'))


def test_the_comparison_runs_the_standard_suite():
    """config/studies/policy.yaml: robustness.yaml's conditions; none, network, pi, policy."""
    suite, comparison = _raw('config/studies/robustness.yaml'), _raw(COMPARISON_SPEC)
    for key in ('duration', 'seeds', 'base', 'conditions'):
        assert comparison[key] == suite[key], key
    assert list(comparison['methods']) == ['none', 'network', 'pi', 'policy']
    assert comparison['methods']['policy'] == {
        'compensator.method': 'policy', 'compensator.policy.path': PUBLISHED_POLICY}
    load_spec(ROOT / COMPARISON_SPEC)
    assert load_policy(ROOT / PUBLISHED_POLICY).sizes[-1] == 2


@pytest.mark.slow
@pytest.mark.timeout(300)
def test_readme_comparison_table_equals_a_fresh_computation(monkeypatch, tmp_path, capsys):
    """The README's rows of the base condition, recomputed by the study from the policy."""
    monkeypatch.chdir(ROOT)  # the spec names the policy relative to the repository root
    lines = published_block((ROOT / 'README.md').read_text(encoding='utf-8')).splitlines()
    table = [line for line in lines if line.startswith('|')]
    spec = load_spec(COMPARISON_SPEC)
    assert [line.split('|')[1].strip() for line in table[2:]] == [c.name for c in
                                                                  spec.conditions]
    capsys.readouterr()
    assert study([COMPARISON_SPEC, '--serial', '--no-figures', '--output', str(tmp_path),
                  *[arg for name in RECOMPUTED for arg in ('--only', name)]]) == 0
    fresh = capsys.readouterr().out.strip().splitlines()
    assert table[:2] == fresh[:2]
    published = {line.split('|')[1].strip(): line for line in table[2:]}
    for line in fresh[2:]:
        assert published[line.split('|')[1].strip()] == line
    assert (ROOT / FIGURE).stat().st_size > 10_000
