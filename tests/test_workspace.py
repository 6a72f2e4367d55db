"""The workspace, its setup scripts and the minimal ros2 shim (issue 2)."""

import ast
import os
from pathlib import Path
import re
import shutil
import stat
import subprocess
import sys

import pytest

ROOT = Path(__file__).resolve().parents[1]
SHIM = ROOT / 'scripts' / 'bin' / 'ros2'
TIMEOUT = 60


def setup_py_executables():
    """Return the executable names of src/nnref/setup.py (without running it).

    The graph's nodes (``NODE_NAMES``, read by setup.py from nnref/lockstep/topics.py) and
    its other tools (``TOOLS``).
    """
    from nnref.lockstep.topics import NODE_NAMES

    tree = ast.parse((ROOT / 'src' / 'nnref' / 'setup.py').read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Assign) and any(
                isinstance(t, ast.Name) and t.id == 'TOOLS' for t in node.targets):
            return sorted([*NODE_NAMES, *ast.literal_eval(node.value)])
    raise AssertionError('TOOLS not found in setup.py')


def run(cmd, env=None, cwd=ROOT, timeout=TIMEOUT):
    """Run cmd with a timeout and return the CompletedProcess (text mode)."""
    return subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True,
                          timeout=timeout, stdin=subprocess.DEVNULL)


def write_exe(path, text):
    """Write an executable file."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    path.chmod(path.stat().st_mode | stat.S_IXUSR | stat.S_IXGRP | stat.S_IXOTH)


@pytest.fixture
def fake_prefix(tmp_path):
    """Yield an install prefix with a package 'fakepkg' registered in a fake ament index."""
    prefix = tmp_path / 'prefix'
    index = prefix / 'share' / 'ament_index' / 'resource_index' / 'packages'
    index.mkdir(parents=True)
    (index / 'fakepkg').write_text('')
    (index / 'emptypkg').write_text('')
    write_exe(prefix / 'lib' / 'fakepkg' / 'echoargs', '#!/bin/sh\nprintf "%s\\n" "$@"\n')
    write_exe(prefix / 'lib' / 'fakepkg' / 'fails', '#!/bin/sh\nexit 7\n')
    (prefix / 'lib' / 'fakepkg' / 'not_executable').write_text('')
    return prefix


def shim_env(tmp_path, prefix, extra_path=()):
    """Environment for the shim: only the given prefix in the index and no real ros2 on PATH."""
    env = dict(os.environ)
    env['AMENT_PREFIX_PATH'] = str(prefix)
    empty = tmp_path / 'emptybin'
    empty.mkdir(exist_ok=True)
    env['PATH'] = os.pathsep.join([str(p) for p in extra_path] + [str(empty)])
    return env


def shim(args, env):
    """Run the shim with this interpreter."""
    return run([sys.executable, str(SHIM)] + list(args), env=env)


def assert_one_line_error(result):
    """Assert a failure with exactly one non-empty stderr line and nothing on stdout."""
    assert result.returncode != 0, result
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith('ros2: error: '), lines[0]
    assert result.stdout == ''
    return lines[0]


# --- the shim, against a fake prefix (independent of the project's executables) ---------------

def test_shim_runs_executable_with_args_passed_through(tmp_path, fake_prefix):
    args = ['--flag', 'with space', '--ros-args', '-p', 'rate:=100.0', '-r', '__node:=x',
            '--params-file', '/tmp/p.yaml', '--', 'tail']
    result = shim(['run', 'fakepkg', 'echoargs'] + args, shim_env(tmp_path, fake_prefix))
    assert result.returncode == 0, result.stderr
    assert result.stdout.splitlines() == args


def test_shim_propagates_exit_code(tmp_path, fake_prefix):
    result = shim(['run', 'fakepkg', 'fails'], shim_env(tmp_path, fake_prefix))
    assert result.returncode == 7


def test_shim_prefix_option(tmp_path, fake_prefix):
    result = shim(['run', '--prefix', 'env NNREF_X=1', 'fakepkg', 'echoargs', 'a'],
                  shim_env(tmp_path, fake_prefix, extra_path=['/usr/bin', '/bin']))
    assert result.returncode == 0, result.stderr
    assert result.stdout.splitlines() == ['a']


def test_shim_unknown_executable(tmp_path, fake_prefix):
    line = assert_one_line_error(
        shim(['run', 'fakepkg', 'nosuch'], shim_env(tmp_path, fake_prefix)))
    assert "'nosuch'" in line and 'echoargs' in line
    assert_one_line_error(shim(['run', 'fakepkg', 'not_executable'],
                               shim_env(tmp_path, fake_prefix)))


def test_shim_unknown_package(tmp_path, fake_prefix):
    line = assert_one_line_error(
        shim(['run', 'nosuchpkg', 'x'], shim_env(tmp_path, fake_prefix)))
    assert "'nosuchpkg'" in line


def test_shim_lists_executables_without_one(tmp_path, fake_prefix):
    line = assert_one_line_error(shim(['run', 'fakepkg'], shim_env(tmp_path, fake_prefix)))
    assert 'echoargs' in line and 'fails' in line and 'not_executable' not in line


@pytest.mark.parametrize('verb', ['nosuchverb', 'topic', 'bag'])
def test_shim_unimplemented_verbs(tmp_path, fake_prefix, verb):
    line = assert_one_line_error(shim([verb, 'list'], shim_env(tmp_path, fake_prefix)))
    assert 'ROS 2 Jazzy' in line and verb in line


def test_shim_defers_to_real_ros2(tmp_path, fake_prefix):
    real = tmp_path / 'realbin' / 'ros2'
    write_exe(real, '#!/bin/sh\necho "REAL $*"\n')
    env = shim_env(tmp_path, fake_prefix, extra_path=[real.parent])
    result = shim(['topic', 'list'], env)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == 'REAL topic list'


def test_shim_ignores_other_shim_copies(tmp_path, fake_prefix):
    copy = tmp_path / 'otherclone' / 'ros2'
    copy.parent.mkdir()
    shutil.copy2(SHIM, copy)
    env = shim_env(tmp_path, fake_prefix, extra_path=[copy.parent])
    assert_one_line_error(shim(['nosuchverb'], env))
    assert shim(['run', 'fakepkg', 'echoargs', 'ok'], env).stdout == 'ok\n'


# --- the project's environment (scripts/test.sh runs pytest inside scripts/env.sh) -------------

def test_layout():
    assert (ROOT / 'ros2_ws' / 'src').is_symlink()
    assert os.readlink(ROOT / 'ros2_ws' / 'src') == '../src'
    assert (ROOT / 'src' / 'nnref' / 'config').is_symlink()
    assert (ROOT / 'src' / 'nnref' / 'config').resolve() == (ROOT / 'config').resolve()
    for path in ['bags/.gitkeep', 'README.md', '.ci/run', 'requirements.txt',
                 'scripts/setup.sh', 'scripts/env.sh', 'scripts/test.sh', 'scripts/demo.sh',
                 'docker/Dockerfile', 'docker/compose.yaml', 'docker/README.md']:
        assert (ROOT / path).exists(), path
    for path in ['scripts/setup.sh', 'scripts/test.sh', 'scripts/demo.sh', 'scripts/bin/ros2',
                 '.ci/run', 'docker/entrypoint.sh']:
        assert os.access(ROOT / path, os.X_OK), path


def test_requirements_are_pinned():
    lines = [line.split('#')[0].strip() for line in
             (ROOT / 'requirements.txt').read_text().splitlines()]
    reqs = [line for line in lines if line]
    assert reqs
    for req in reqs:
        assert re.fullmatch(r'[A-Za-z0-9_.\-]+(\[[a-z0-9,]+\])?==[0-9][A-Za-z0-9.]*'
                            r"(; python_version [<>]=? '3\.[0-9]+')?", req), req
    for line in (ROOT / 'requirements.txt').read_text().splitlines():
        if line.startswith('ros-jazzy-'):
            assert line.rstrip().endswith('# ros'), line


def test_readme_and_ci_use_the_two_commands():
    readme = (ROOT / 'README.md').read_text()
    quick = readme.split('## Quick start', 1)[1].split('\n## ', 1)[0]
    commands = re.findall(r'^(scripts/\S+)$', quick, flags=re.M)
    assert commands == ['scripts/demo.sh', 'scripts/test.sh']
    ci = (ROOT / '.ci' / 'run').read_text()
    assert 'set -euo pipefail' in ci
    assert re.search(r'^scripts/test\.sh$', ci, flags=re.M)


def test_setup_would_not_reinstall():
    result = run(['bash', str(ROOT / 'scripts' / 'setup.sh'), '--check'])
    assert result.returncode == 0, result.stderr


def test_env_has_ros2_and_ament_index():
    assert shutil.which('ros2'), 'no ros2 on PATH: run pytest through scripts/test.sh'
    from ament_index_python.packages import get_package_share_directory
    from ament_index_python.resources import has_resource
    assert Path(get_package_share_directory('sensor_msgs'), 'msg', 'JointState.msg').is_file()
    assert has_resource('rosidl_interfaces', 'sensor_msgs')
    mode = (ROOT / '.venv' / '.nnref-mode').read_text().split()[0]
    if mode == 'wheels':
        assert str(ROOT / '.venv') in os.environ['AMENT_PREFIX_PATH'].split(os.pathsep)


def test_config_installed_to_share():
    from ament_index_python.packages import get_package_share_directory
    share = Path(get_package_share_directory('nnref'))
    for sub in ['', 'scenarios', 'studies']:
        for source in sorted((ROOT / 'config' / sub).glob('*.yaml')):
            installed = share / 'config' / sub / source.name
            assert installed.exists(), f'{installed} missing: rerun scripts/setup.sh'
            assert installed.resolve() == source.resolve() or \
                installed.read_bytes() == source.read_bytes()


def test_ros2_run_resolves_project_executables():
    ros2 = shutil.which('ros2')
    assert ros2
    result = run([ros2, 'run', 'nnref', 'no_such_executable'])
    assert result.returncode != 0
    if 'nnref-ros2-shim' in Path(ros2).read_text(errors='replace'):
        line = assert_one_line_error(result)
        for name in setup_py_executables():
            assert name in line
        assert_one_line_error(run([ros2, 'nosuchverb']))
        assert_one_line_error(run([ros2, 'run', 'nosuchpkg', 'x']))
    from ament_index_python.packages import get_package_prefix
    lib = Path(get_package_prefix('nnref'), 'lib', 'nnref')
    for name in setup_py_executables():
        assert os.access(lib / name, os.X_OK), name


def test_node_subprocess_inherits_working_ros():
    code = (
        'import rclpy\n'
        'from rclpy.context import Context\n'
        'from sensor_msgs.msg import JointState\n'
        'ctx = Context()\n'
        'rclpy.init(context=ctx)\n'
        'node = rclpy.create_node("probe", context=ctx)\n'
        'node.create_publisher(JointState, "probe", 1).publish(JointState(name=["j"]))\n'
        'node.destroy_node()\n'
        'rclpy.shutdown(context=ctx)\n'
        'print("ok")\n'
    )
    result = run([sys.executable, '-c', code], env=dict(os.environ))
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == 'ok'


@pytest.mark.slow
@pytest.mark.timeout(300)
def test_test_sh_fails_when_no_test_runs():
    result = run(['bash', str(ROOT / 'scripts' / 'test.sh'), 'tests/test_workspace.py',
                  '-k', 'zz_no_such_test_zz', '-p', 'no:cacheprovider'], timeout=280)
    assert result.returncode == 1, result.stdout + result.stderr
    assert 'collected no tests' in result.stderr
