"""Lint in the ROS ecosystem's style (ruff as ament_flake8/ament_pep257), shell and docker."""

from pathlib import Path
import re
import shutil
import subprocess
import sys

import pytest
from test_workspace import setup_py_executables
import yaml

from nnref.lockstep.topics import NODE_NAMES

ROOT = Path(__file__).resolve().parents[1]
SHELL_SCRIPTS = sorted(str(p.relative_to(ROOT)) for p in (ROOT / 'scripts').glob('*.sh')) + [
    '.ci/run', 'docker/entrypoint.sh']


def run(cmd, timeout=120):
    """Run cmd in the repository root and return the CompletedProcess (text mode)."""
    return subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=timeout,
                          stdin=subprocess.DEVNULL)


def tool(name):
    """Return the path of a lint tool installed from requirements.txt."""
    found = shutil.which(name) or shutil.which(name, path=str(Path(sys.executable).parent))
    assert found, f'{name} not found: it is pinned in requirements.txt (run scripts/setup.sh)'
    return found


def test_ruff_ament_style():
    """Every Python file of src/, tests/ and scripts/ (the ros2 shim included) passes ruff."""
    result = run([sys.executable, '-m', 'ruff', 'check', '--no-cache', '--output-format',
                  'concise', 'src', 'tests', 'scripts', 'scripts/bin/ros2'])
    assert result.returncode == 0, (
        'ruff (ament style, pyproject.toml) found problems; `ruff check --fix` fixes the import '
        'order:\n' + result.stdout + result.stderr)


def test_ruff_config_is_ament_style():
    tomllib = pytest.importorskip('tomllib')
    config = tomllib.loads((ROOT / 'pyproject.toml').read_text())['tool']['ruff']
    assert config['line-length'] == 99
    assert config['lint']['flake8-quotes']['inline-quotes'] == 'single'
    assert config['lint']['pydocstyle']['convention'] == 'pep257'
    assert {'E', 'W', 'F', 'Q', 'D', 'I'} <= set(config['lint']['select'])


def test_shell_scripts_shellcheck():
    result = run([tool('shellcheck'), '-x', '-S', 'warning'] + SHELL_SCRIPTS)
    assert result.returncode == 0, result.stdout + result.stderr


@pytest.mark.parametrize('script', [s for s in SHELL_SCRIPTS if s != 'scripts/env.sh'])
def test_shell_scripts_strict_mode(script):
    text = (ROOT / script).read_text()
    assert text.startswith('#!/usr/bin/env bash\n'), script
    assert re.search(r'^set -e\w*o pipefail$', text, flags=re.M), script


def test_dockerfile_hadolint():
    result = run([tool('hadolint'), '--no-color', 'docker/Dockerfile'])
    assert result.returncode == 0, result.stdout + result.stderr


def test_dockerfile_copies_existing_paths():
    copies = re.findall(r'^COPY\s+(.+)$', (ROOT / 'docker' / 'Dockerfile').read_text(),
                        flags=re.M)
    assert copies
    for line in copies:
        *sources, _dest = line.split()
        for source in sources:
            assert (ROOT / source).exists(), source


def test_compose_runs_each_node_as_a_service():
    compose = yaml.safe_load((ROOT / 'docker' / 'compose.yaml').read_text())
    services = compose['services']
    assert sorted(services) == sorted(NODE_NAMES)
    executables = setup_py_executables()
    for name, service in services.items():
        assert service['command'][:4] == ['ros2', 'run', 'nnref', name]
        assert name in executables
        assert service['build']['dockerfile'] == 'docker/Dockerfile'
        assert service['environment']['ROS_DOMAIN_ID']
        # The recorder starts first and stops last (what the nodes hand over as they exit).
        assert name == 'recorder' or service['depends_on'] == ['recorder'], name


def test_compose_environment_is_the_one_the_two_host_test_proves():
    """docker/compose.yaml gives every service the environment the two-host test runs with."""
    from nnref.bench.hosts import Host

    compose = yaml.safe_load((ROOT / 'docker' / 'compose.yaml').read_text())
    for name, service in compose['services'].items():
        env = service['environment']
        tested = Host('A', 'ns', '10.0.0.1', '10.0.0.2').ros_environment(
            int(env['ROS_DOMAIN_ID']), 'subnet')
        assert {k: str(v) for k, v in env.items()} == tested, name
    recorder = compose['services']['recorder']['command']
    assert any(arg.startswith('wait_for_topics:=') for arg in recorder)


def test_compose_is_generated_from_the_graph_spec():
    """docker/compose.yaml is what ``nnref.lockstep.compose`` writes from the graph spec."""
    from nnref.lockstep.compose import compose_yaml, services
    from nnref.lockstep.spec import graph

    assert (ROOT / 'docker' / 'compose.yaml').read_text() == compose_yaml(), (
        'docker/compose.yaml is stale: run '
        'python -m nnref.lockstep.spec compose > docker/compose.yaml')
    # And what it writes is the spec's graph, field by field.
    parsed = yaml.safe_load(compose_yaml())['services']
    spec = graph('compensated', record='bags/compose.mcap', overwrite=True, directory='config')
    assert list(parsed) == [run.name for run in spec.runs] == list(services())
    for run in spec.runs:
        assert parsed[run.name]['command'] == ['ros2', 'run', 'nnref', run.name,
                                               *run.ros_args()], run.name
