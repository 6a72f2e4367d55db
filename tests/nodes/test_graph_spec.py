"""The graph specification: nodes, files, remaps and start counts of every scenario."""

import os
import subprocess
import sys

import pytest

from nnref.core.scenarios import CELLS, SCENARIO_NAMES
from nnref.lockstep import spec
from nnref.lockstep.topics import (
    DESIRED_TRAJECTORY,
    ENDPOINTS,
    INTERFACE_TYPES,
    REFERENCE_TRAJECTORY,
)


def _parameters(run):
    return dict(run.parameters)


@pytest.mark.parametrize('name', SCENARIO_NAMES)
def test_every_scenario_has_its_files_and_nodes(name):
    """node.yaml, the cell's overlay, compensated.yaml when compensated; the plant last."""
    graph = spec.graph(name, record='/tmp/run.mcap')
    compensated = name in CELLS
    assert [r.name for r in graph.runs] == [
        'recorder', 'controller', *(['compensator'] if compensated else []), 'trajectory',
        'plant']
    cell = CELLS.get(name, name)
    for run in graph.runs:
        files = [os.path.relpath(f, spec.config_dir()) for f in run.files]
        if run.name == 'recorder':
            assert files == ['recorder.yaml']
        else:
            assert files == [f'{run.name}.yaml', os.path.join('scenarios', f'{cell}.yaml'),
                             *([os.path.join('scenarios', 'compensated.yaml')]
                               if compensated else [])]
        assert all(os.path.isfile(f) for f in run.files)


def test_without_a_compensator_the_task_feeds_the_controller():
    remap = ((DESIRED_TRAJECTORY, REFERENCE_TRAJECTORY),)
    assert spec.graph('uncertain').run('trajectory').remaps == remap
    assert spec.graph('compensated').run('trajectory').remaps == ()
    assert spec.graph('compensated', compensator=False).run('trajectory').remaps == remap


@pytest.mark.parametrize('kwargs, subscribers', [
    ({'scenario': 'compensated'}, ['controller', 'compensator', 'trajectory']),
    ({'scenario': 'compensated', 'record': 'b.mcap'},
     ['recorder', 'controller', 'compensator', 'trajectory']),
    ({'scenario': 'uncertain', 'record': 'b.mcap'}, ['recorder', 'controller', 'trajectory']),
    ({'scenario': 'compensated', 'record': 'b.mcap', 'extra_subscribers': ('probe',)},
     ['recorder', 'controller', 'compensator', 'trajectory', 'probe']),
    # scripts/cell.sh: the compensator is started elsewhere, but the plant waits for it.
    ({'scenario': 'uncertain', 'compensator': True, 'elsewhere': ('compensator',),
      'record': 'b.mcap'}, ['recorder', 'controller', 'compensator', 'trajectory']),
])
def test_the_plant_waits_for_every_joint_state_subscriber_by_name(kwargs, subscribers):
    plant = spec.graph(**kwargs).run('plant')
    assert _parameters(plant)['lockstep.subscribers'] == subscribers
    assert _parameters(plant)['start_delay'] == spec.PROCESS_START_DELAY
    assert 'start_delay' not in _parameters(spec.graph('nominal', processes=False).run('plant'))


@pytest.mark.parametrize('name', SCENARIO_NAMES)
def test_the_recorder_waits_for_every_published_step_topic(name):
    """wait_for_topics: what the graph publishes besides /joint_states, /clock, /diagnostics."""
    graph = spec.graph(name, record='b.mcap')
    waits = set(_parameters(graph.run('recorder'))['wait_for_topics'])
    members = [n for n in ENDPOINTS if graph.compensator or n != 'compensator']
    published = {t for n in members for t in ENDPOINTS[n].publishes}
    if not graph.compensator:
        published = (published - {DESIRED_TRAJECTORY}) | {REFERENCE_TRAJECTORY}
    assert waits == published - {'/joint_states', '/clock'}
    assert waits <= set(INTERFACE_TYPES)


def test_ros_args_quote_strings_and_write_lists():
    run = spec.NodeRun('recorder', ('a.yaml',), parameters=(
        ('output', "it's off.mcap"), ('overwrite', True), ('topics', ['/a', '/b']),
        ('duration', 1.0), ('n', 3)))
    assert run.ros_args() == ['--ros-args', '--params-file', 'a.yaml', '-p',
                              "output:='it''s off.mcap'", '-p', 'overwrite:=true', '-p',
                              "topics:=['/a','/b']", '-p', 'duration:=1.0', '-p', 'n:=3']


def test_bad_requests_are_one_line_errors():
    with pytest.raises(spec.SpecError, match="unknown scenario 'bogus'"):
        spec.graph('bogus')
    with pytest.raises(spec.SpecError, match='node compensator is not in the graph'):
        spec.graph('uncertain', start=('compensator',))
    with pytest.raises(spec.SpecError, match='node compensator is not in the graph'):
        spec.graph('uncertain', elsewhere=('compensator',))
    cell = spec.graph('uncertain', compensator=True, elsewhere=('compensator',))
    assert [run.name for run in cell.runs] == ['controller', 'trajectory', 'plant']


def _cli(*args):
    return subprocess.run([sys.executable, '-m', 'nnref.lockstep.spec', *args],
                          capture_output=True, timeout=60)


def test_command_line_for_the_scripts():
    """The launch command prints name, arguments, empty field per node (NUL-separated)."""
    done = _cli('launch', '--scenario', 'compensated', '--start', 'compensator',
                '--timing', 'realtime')
    assert done.returncode == 0, done.stderr
    words = done.stdout.decode().split('\0')
    assert words[0] == 'compensator' and words[-2:] == ['', '']
    assert words[1:-2] == spec.graph('compensated', timing='realtime',
                                     start=('compensator',)).runs[0].ros_args()
    done = _cli('scenarios', '--cells')
    assert done.stdout.decode().split() == [n for n in SCENARIO_NAMES if n not in CELLS]
    done = _cli('launch', '--scenario', 'bogus')
    assert done.returncode == 2
    lines = done.stderr.decode().strip().splitlines()
    assert len(lines) == 1 and "unknown scenario 'bogus'" in lines[0]
