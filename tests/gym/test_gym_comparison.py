"""The learned policy on the standard suite: the comparison spec and its published table."""

import pathlib

import pytest
import yaml

from nnref.core.laws.policy import load_policy
from nnref.gym.cli import (
    COMPARISON_METHODS,
    comparison_spec,
    FIGURE,
    published_block,
    PUBLISHED_POLICY,
    SUITE,
)
from nnref.gym.cli import main as gym
from nnref.study.cli import main as study
from nnref.study.spec import load_spec, parse_spec

ROOT = pathlib.Path(__file__).resolve().parents[2]
RECOMPUTED = ('base',)


def test_the_comparison_runs_the_standard_suite(monkeypatch, tmp_path):
    """The comparison spec: the suite's conditions, its rivals' overrides, and the policy."""
    monkeypatch.chdir(ROOT)
    suite = yaml.safe_load((ROOT / SUITE).read_text(encoding='utf-8'))
    data = comparison_spec(PUBLISHED_POLICY)
    for key in ('duration', 'seeds', 'base', 'conditions'):
        assert data[key] == suite[key], key
    assert list(data['methods']) == [*COMPARISON_METHODS, 'policy']
    for method in COMPARISON_METHODS:
        assert data['methods'][method] == suite['methods'][method]
    assert data['methods']['policy'] == {
        'compensator.method': 'policy', 'compensator.policy.path': PUBLISHED_POLICY}
    parse_spec(data)
    out = tmp_path / 'policy.yaml'
    assert gym(['spec', PUBLISHED_POLICY, str(out), '--policy-only']) == 0
    assert [m.name for m in load_spec(out).methods] == ['policy']
    assert load_policy(ROOT / PUBLISHED_POLICY).sizes[-1] == 2


@pytest.mark.slow
@pytest.mark.timeout(300)
def test_readme_comparison_table_equals_a_fresh_computation(monkeypatch, tmp_path, capsys):
    """The README's rows of the base condition, recomputed by the study from the policy."""
    monkeypatch.chdir(ROOT)  # the spec names the policy relative to the repository root
    lines = published_block((ROOT / 'README.md').read_text(encoding='utf-8')).splitlines()
    table = [line for line in lines if line.startswith('|')]
    spec_path = tmp_path / 'policy.yaml'
    assert gym(['spec', PUBLISHED_POLICY, str(spec_path)]) == 0
    spec = load_spec(spec_path)
    assert [line.split('|')[1].strip() for line in table[2:]] == [c.name for c in
                                                                  spec.conditions]
    capsys.readouterr()
    assert study([str(spec_path), '--serial', '--no-figures', '--output', str(tmp_path / 'o'),
                  *[arg for name in RECOMPUTED for arg in ('--only', name)]]) == 0
    fresh = capsys.readouterr().out.strip().splitlines()
    assert table[:2] == fresh[:2]
    published = {line.split('|')[1].strip(): line for line in table[2:]}
    for line in fresh[2:]:
        assert published[line.split('|')[1].strip()] == line
    assert (ROOT / FIGURE).stat().st_size > 10_000
