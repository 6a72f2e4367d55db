"""Hostile parameter files given to the nodes with --params-file (issue 19, item 7).

Each file is given to a node started as a separate `ros2 run` process (and to the in-process
graph): one line, exit 2, in seconds, before rcl reads it. Before: a duplicate key was taken
(the last one won), a 10 MB string value gave a 10-million-character line, a file of 616,800
unknown keys gave no answer in 90 s (80,000: 43 s). The time bounds are loose (a shared
machine): the point is seconds, not minutes.
"""

import os
import subprocess
import time

import pytest

from nnref.nodes.graph.in_process import run_graph
from nnref.nodes.runtime.param_files import MAX_BYTES, MAX_ITEMS, MAX_PARAMETERS
from nnref.nodes.runtime.parameters import ConfigurationError

BOUND_S = 10.0
"""Wall seconds a refusal may take here (measured 0.5-1.3 s on the loaded 2-core machine)."""


def _section(node, body):
    return f'{node}:\n  ros__parameters:\n' + body


def _refused(node, path, *extra):
    """Start ``ros2 run nnref NODE --ros-args --params-file PATH``; return its one error line."""
    start = time.monotonic()
    done = subprocess.run(['ros2', 'run', 'nnref', node, '--ros-args', '--params-file',
                           str(path), *extra], stdin=subprocess.DEVNULL, capture_output=True,
                          text=True, timeout=60)
    took = time.monotonic() - start
    lines = (done.stdout + done.stderr).strip().splitlines()
    assert done.returncode == 2, (path, lines[-3:])
    assert len(lines) == 1, [line[:300] for line in lines[:5]]
    assert lines[0].startswith(f'{node}: error: '), lines[0][:300]
    assert took < BOUND_S, f'{path}: refused after {took:.1f} s'
    assert 'Traceback' not in lines[0]
    return lines[0]


@pytest.mark.timeout(120)
def test_duplicate_keys_are_refused_naming_the_key(tmp_path):
    """A key twice in a mapping, or a parameter twice in a section: refused, the key named."""
    cases = {
        'plant': ('    wall:\n      stiffness: 1000.0\n    wall:\n      stiffness: 5000.0\n',
                  "line 5: duplicate key 'wall' in plant.ros__parameters"),
        'recorder': ("    output: '/tmp/a.mcap'\n    output: '/tmp/b.mcap'\n",
                     "line 4: duplicate key 'output' in recorder.ros__parameters"),
        'controller': ('    gains:\n      force_mass: 1.0\n    gains.force_mass: 2.0\n',
                       "line 5: parameter 'gains.force_mass' of controller is given twice"),
    }
    for node, (body, expected) in cases.items():
        path = tmp_path / f'{node}.yaml'
        path.write_text(_section(node, body))
        line = _refused(node, path)
        assert expected in line and 'rcl would take the last one' in line, line
    top = tmp_path / 'sections.yaml'  # the node's section twice
    top.write_text(_section('plant', '    duration: 1.0\n') * 2)
    assert "duplicate key 'plant'" in _refused('plant', top)


@pytest.mark.timeout(120)
def test_long_values_are_clipped_and_huge_files_refused(tmp_path):
    """A 10 MB value: refused by size; a 0.9 MB one: its error line quotes 200 characters."""
    huge = tmp_path / 'huge.yaml'
    huge.write_text(_section('plant', "    wall:\n      profile: '" + 'x' * 10_000_000 + "'\n"))
    line = _refused('plant', huge)
    assert f'more than the {MAX_BYTES}' in line and len(line) < 300, line
    long = tmp_path / 'long.yaml'
    long.write_text(_section('plant', "    wall:\n      profile: '" + 'x' * 900_000 + "'\n"))
    line = _refused('plant', long)
    assert "'wall.profile' = 'xxx" in line and '(900002 characters) is not one of' in line
    assert len(line) < 400, len(line)
    # The same through -p on the command line.
    line = _refused('plant', tmp_path / 'long.yaml', '-p', 'wall.position:=' + 'y' * 100_000)
    assert len(line) < 400, len(line)


@pytest.mark.timeout(180)
def test_files_of_many_unknown_keys_are_refused_in_seconds(tmp_path):
    """Unknown keys by the ten thousand: the first one named, in seconds (rcl: minutes)."""
    issue = tmp_path / 'issue.yaml'  # the issue's file: 616,800 unknown keys, 10 MB
    issue.write_text(_section('plant', ''.join(f'    k{i}: 1.0\n' for i in range(616_800))))
    assert f'more than the {MAX_BYTES}' in _refused('plant', issue)
    unknown = tmp_path / 'unknown.yaml'  # just below the size bound: 60,000 keys
    unknown.write_text(_section('plant', ''.join(f'    k{i}: 1.0\n' for i in range(60_000))))
    assert os.path.getsize(unknown) < MAX_BYTES
    line = _refused('plant', unknown)
    assert "line 3: unknown parameter 'k0' for node plant" in line, line
    wildcard = tmp_path / 'wildcard.yaml'  # a section for every node (rcl's '/**')
    wildcard.write_text(_section('/**', '    wall:\n      stifness: 1.0\n'))
    assert "unknown parameter 'wall.stifness' for node plant" in _refused('plant', wildcard)
    other = tmp_path / 'other.yaml'  # keys of another node: rcl parses them all the same
    other.write_text(_section('other', ''.join(f'    k{i}: 1.0\n' for i in range(60_000))))
    line = _refused('plant', other)
    assert f'more than {MAX_PARAMETERS} parameters (line {MAX_PARAMETERS + 3})' in line, line
    items = tmp_path / 'list.yaml'  # a list of 200,000 values (rcl: more than 60 s)
    items.write_text(_section('plant', '    wall:\n      stiffness: ['
                              + ', '.join(['1.0'] * 200_000) + ']\n'))
    line = _refused('plant', items)
    assert f'a list of more than {MAX_ITEMS} values in plant.ros__parameters.wall' in line


@pytest.mark.timeout(120)
def test_values_refused_as_before_and_special_files(tmp_path):
    """.nan, .inf and a list for a float: one line as before; a FIFO is not read."""
    for value, expected in (('.nan', "'wall.stiffness' = nan is out of range"),
                            ('.inf', "'wall.stiffness' = inf is out of range"),
                            ('[1.0, 2.0]', "'wall.stiffness' has the wrong type")):
        path = tmp_path / 'value.yaml'
        path.write_text(_section('plant', f'    wall:\n      stiffness: {value}\n'))
        assert expected in _refused('plant', path)
    fifo = tmp_path / 'params.fifo'
    os.mkfifo(fifo)
    assert 'not a regular file' in _refused('plant', fifo)


def test_in_process_graph_checks_its_files(tmp_path):
    """The in-process graph refuses the same files, naming the node, before rclpy starts."""
    dup = tmp_path / 'dup.yaml'
    dup.write_text(_section('controller', '    gains:\n      force_mass: 1.0\n'
                            '      force_mass: 2.0\n'))
    start = time.monotonic()
    with pytest.raises(ConfigurationError, match="controller: parameter file .*line 5: "
                       "duplicate key 'force_mass' in controller.ros__parameters.gains"):
        run_graph('nominal', 0.05, param_files=[str(dup)], timeout=30.0)
    assert time.monotonic() - start < BOUND_S


def test_sections_are_matched_as_rcl_matches_them(tmp_path):
    """Node paths with wildcards: the node's own sections checked, others' left to them."""
    from nnref.nodes.plant_node import PlantNode
    from nnref.nodes.runtime.param_files import check_file, declared_names

    declared = declared_names(PlantNode)
    path = tmp_path / 'sections.yaml'
    for node, applies in (('plant', True), ('/plant', True), ('/*', True), ('/**/plant', True),
                          ('/' + '**/' * 300 + 'plant', True), ('/ns/plant', False),
                          ('controller', False), ('/*/*', False)):
        path.write_text(_section(node, '    wall:\n      stifness: 1.0\n'))
        start = time.monotonic()
        if applies:
            with pytest.raises(ConfigurationError, match="unknown parameter 'wall.stifness'"):
                check_file(str(path), 'plant', declared)
        else:
            check_file(str(path), 'plant', declared)
        assert time.monotonic() - start < BOUND_S, node[:40]
