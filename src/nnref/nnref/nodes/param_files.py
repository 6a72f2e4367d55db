"""ROS 2 parameter YAML files: locate the package's files and turn them into overrides."""

import os

from rclpy.parameter import Parameter
import yaml

from nnref.nodes.parameters import ConfigurationError

NODE_NAMES = ('plant', 'controller', 'trajectory', 'compensator', 'recorder')
SCENARIO_FILES = {
    'nominal': ('nominal.yaml',),
    'uncertain': ('uncertain.yaml',),
    # 'compensated' is 'uncertain' (the very same file) plus the compensator's settings.
    'compensated': ('uncertain.yaml', 'compensated.yaml'),
    'unknown_model': ('unknown_model.yaml',),
    'unknown_model_compensated': ('unknown_model.yaml', 'compensated.yaml'),
}


def config_dir():
    """Return the directory of the package's parameter files (installed share, else source)."""
    try:
        from ament_index_python.packages import get_package_share_directory
        share = os.path.join(get_package_share_directory('nnref'), 'config')
        if os.path.isdir(share):
            return share
    except (ImportError, LookupError, OSError, ValueError):
        pass
    here = os.path.dirname(os.path.abspath(__file__))
    return os.path.normpath(os.path.join(here, '..', '..', '..', '..', 'config'))


def node_param_files(node, scenario, directory=None):
    """Return the parameter files of ``node`` in ``scenario``: its own, then the overlays."""
    if scenario not in SCENARIO_FILES:
        raise ConfigurationError(f'unknown scenario {scenario!r}; choose one of '
                                 f"{', '.join(SCENARIO_FILES)}")
    d = directory or config_dir()
    files = [os.path.join(d, f'{node}.yaml')]
    return files + [os.path.join(d, 'scenarios', f) for f in SCENARIO_FILES[scenario]]


def _flatten(prefix, tree, out):
    for key, value in tree.items():
        name = f'{prefix}.{key}' if prefix else str(key)
        if isinstance(value, dict):
            _flatten(name, value, out)
        else:
            out[name] = value


def load_param_files(paths):
    """Return {node name: {parameter name: value}} merged from ROS 2 parameter files.

    Later files override earlier ones, as with repeated ``--params-file``. Keys '/**' apply
    to every node.
    """
    merged = {}
    for path in paths:
        try:
            with open(path, encoding='utf-8') as f:
                data = yaml.safe_load(f) or {}
        except OSError as exc:
            raise ConfigurationError(
                f'cannot read parameter file {path}: {exc.strerror}') from None
        except yaml.YAMLError as exc:
            raise ConfigurationError(f'parameter file {path} is not valid YAML: '
                                     f'{str(exc).splitlines()[0]}') from None
        if not isinstance(data, dict):
            raise ConfigurationError(f'parameter file {path} must map node names to parameters')
        for node, section in data.items():
            params = (section or {}).get('ros__parameters') if isinstance(section, dict) else None
            if not isinstance(params, dict):
                raise ConfigurationError(f"{path}: node '{node}' has no ros__parameters mapping")
            _flatten('', params, merged.setdefault(str(node).lstrip('/'), {}))
    return merged


def overrides_for(node_name, merged, extra=None):
    """Return rclpy Parameters for ``node_name`` from merged files ('**' first) and extras."""
    values = dict(merged.get('**', {}))
    values.update(merged.get(node_name, {}))
    values.update(extra or {})
    return [Parameter(name, value=value) for name, value in values.items()]
