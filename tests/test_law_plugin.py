"""A law of another package, the README's example, runs in the node, the graph and the study.

The package is built from the README's own code blocks (section "Write your own law") and
installed with pip into a directory that the test's processes put on their path: an installed
distribution with an entry point in the group ``nnref.laws``, as ``pip install`` into nnref's
environment would make it, without changing that environment for the other tests.
"""

import csv
import os
import re
import subprocess
import sys

import pytest
from script_helpers import cell_with_compensator, ROOT

from nnref.analysis.reader import read_bag

SECTION = '## Write your own law'


def _blocks():
    text = (ROOT / 'README.md').read_text(encoding='utf-8')
    section = text[text.index(SECTION):]
    section = section[:section.index('\n## ', len(SECTION))]
    return dict(re.findall(r'```(python|toml)\n(.*?)```', section, flags=re.S))


@pytest.fixture(scope='module')
def plugin(tmp_path_factory):
    """Install the README's example law; yield the environment that sees it."""
    blocks = _blocks()
    package = tmp_path_factory.mktemp('my-law')
    (package / 'nnref_example_law.py').write_text(blocks['python'], encoding='utf-8')
    (package / 'pyproject.toml').write_text(blocks['toml'], encoding='utf-8')
    site = tmp_path_factory.mktemp('site')
    subprocess.run([sys.executable, '-m', 'pip', 'install', '--quiet', '--no-deps',
                    '--no-build-isolation', '--no-index', '--target', str(site), str(package)],
                   check=True, capture_output=True, timeout=120)
    env = dict(os.environ)
    env['PYTHONPATH'] = os.pathsep.join([str(site), env.get('PYTHONPATH', '')])
    return env


def _python(env, code, timeout=120):
    done = subprocess.run([sys.executable, '-c', code], env=env, capture_output=True,
                          text=True, timeout=timeout, stdin=subprocess.DEVNULL)
    assert done.returncode == 0, done.stdout + done.stderr
    return done.stdout


def test_the_example_is_about_30_lines():
    """The README's law is short: about 30 lines of code (docstrings and blank lines aside)."""
    code = [line for line in _blocks()['python'].splitlines()
            if line.strip() and not line.strip().startswith(('"""', '#'))]
    assert len(code) <= 32, len(code)


def test_the_plugin_law_runs_in_the_core_and_the_in_process_graph(plugin):
    """Method 'observer' is registered; the graph with it equals the core loop to 1e-9."""
    out = _python(plugin, """
import numpy as np
from nnref.core.laws.registry import LAWS
from nnref.core.scenarios import scenario, with_factors
from nnref.core.simulation import simulate
from nnref.nodes.graph.in_process import run_graph
assert 'observer' in LAWS, list(LAWS)
s = with_factors(scenario('compensated'), {'compensator.method': 'observer',
                                           'compensator.observer.leak': 0.02})
core = simulate(s, 1.0)
run = run_graph('compensated', 1.0, timeout=60.0, overrides={'compensator': {
    'method': 'observer', 'observer.leak': 0.02}})
diff = max(float(np.max(np.abs(getattr(run.result, f) - getattr(core, f))))
           for f in ('tau', 'phi', 'reference', 'q'))
off = simulate(with_factors(s, {'compensator.mode': 'off'}), 1.0)
print(diff, float(np.abs(core.phi).max()), float(np.abs(core.tau - off.tau).max()))
""")
    diff, phi, effect = map(float, out.split())
    assert diff <= 1e-9
    assert phi > 0.0 and effect > 0.1  # it compensates: the torques differ from no law's


@pytest.mark.slow
@pytest.mark.timeout(240)
def test_the_plugin_law_runs_as_the_compensator_node(plugin, tmp_path):
    """scripts/compensator.sh --method observer in front of scripts/cell.sh: every step."""
    bag = tmp_path / 'cell.mcap'
    cell_with_compensator(['--duration', '1.0', '--record', str(bag)], ['--method', 'observer'],
                          env=plugin)
    corrections = read_bag(str(bag)).messages['/compensator/correction']
    stamps = {(m.header.stamp.sec, m.header.stamp.nanosec) for _, m in corrections}
    assert len(stamps) == 200
    assert max(abs(m.vector.y) for _, m in corrections) > 0.0  # phi_p of the observer


def test_an_unknown_method_is_one_line_and_exit_2(plugin):
    """A method nobody registered: the node refuses it with one line naming the known ones."""
    done = subprocess.run(['ros2', 'run', 'nnref', 'compensator', '--ros-args', '-p',
                           'method:=observr'], env=plugin, stdin=subprocess.DEVNULL,
                          capture_output=True, text=True, timeout=60)
    lines = [line for line in (done.stdout + done.stderr).strip().splitlines()
             if not line.startswith('[INFO]')]
    assert done.returncode == 2, lines
    assert len(lines) == 1 and 'observer' in lines[0] and 'observr' in lines[0], lines


@pytest.mark.slow
@pytest.mark.timeout(240)
def test_the_plugin_law_runs_in_the_study_on_dask(plugin, tmp_path):
    """A study spec compares the plug-in with nnref's law on a Dask LocalCluster."""
    spec = tmp_path / 'mine.yaml'
    spec.write_text('name: mine\nduration: 1.0\nseeds: [1]\nmethods:\n'
                    '  network: {}\n'
                    '  observer: {compensator.method: observer, compensator.observer.leak: 0.02}\n'
                    'conditions:\n  - name: base\n', encoding='utf-8')
    out = tmp_path / 'out'
    done = subprocess.run([sys.executable, '-m', 'nnref.study.cli', str(spec), '--output',
                           str(out), '--workers', '1', '--no-figures'], env=plugin, cwd=ROOT,
                          stdin=subprocess.DEVNULL, capture_output=True, text=True,
                          timeout=200)
    assert done.returncode == 0, done.stderr
    with open(out / 'runs.csv', newline='', encoding='utf-8') as f:
        observer = [row for row in csv.DictReader(f) if row['method'] == 'observer']
    assert len(observer) == 1 and observer[0]['status'] == 'ok', observer
    assert float(observer[0]['force_rms_last_1s_N']) > 0.0
