"""The parameter files in config/, written from the configuration dataclasses.

``config/<node>.yaml`` lists every parameter of a node with the description and unit of its
dataclass field as a comment. tests/nodes/test_parameters.py checks that the files equal what
this module writes, so a new field reaches the files by running
``python -m nnref.nodes.graph.config_files config/``. (The scenario overlays in
config/scenarios/ are written by hand; the same test checks them against the presets.)

Shared values (``timing``, ``period``; the controller's published ``gains.*``, which the
compensator's training signal uses too) are written into each node's file rather than into one
'/**' file: rcl resolves parameter-file entries in the order their node names first appear, so
a '/**' file loaded first makes every ``-p name:=value`` override (rcl stores those under '/**'
too) silently lose against a node's own file (measured with rclpy 7.1.6: ``-p duration:=3.0``
ran 5 s). The one place of each value is its dataclass field.
"""

import os
import sys

from nnref.core import schema
from nnref.lockstep.spec import node_class
from nnref.lockstep.topics import NODE_NAMES

NOTE = ('# Generated from the configuration dataclasses (python -m '
        'nnref.nodes.graph.config_files config/).\n'
        '# Doubles are written with a decimal point (100.0): ROS 2 parameters are typed.')


def node_leaves(cls):
    """Return the schema leaves a node class declares (configuration, then options)."""
    config = schema.leaves(cls.CONFIG, cls.PREFIX) if cls.CONFIG else []
    return config + schema.leaves(cls.OPTIONS)


def _value(v):
    if isinstance(v, bool):
        return 'true' if v else 'false'
    if isinstance(v, str):
        return repr(v)
    if isinstance(v, tuple):
        return '[' + ', '.join(_value(x) for x in v) + ']'
    return repr(v)


def parameters_yaml(node, leaves):
    """Return the text of a ROS 2 parameter file for ``node`` with the values of ``leaves``."""
    lines = [f'{node}:', '  ros__parameters:']
    opened = []
    for leaf in leaves:
        parts = leaf.name.split('.')
        common = 0
        while (common < min(len(opened), len(parts) - 1)
               and opened[common] == parts[common]):
            common += 1
        del opened[common:]
        for depth in range(common, len(parts) - 1):
            lines.append('    ' + '  ' * depth + parts[depth] + ':')
            opened.append(parts[depth])
        indent = '    ' + '  ' * (len(parts) - 1)
        lines.append(f'{indent}# {leaf.spec.text()}')
        if leaf.default and leaf.spec.item is str:  # a list of strings, one per line
            lines.append(f'{indent}{parts[-1]}:')
            lines += [f'{indent}  - {_value(v)}' for v in leaf.default]
        else:
            lines.append(f'{indent}{parts[-1]}: {_value(leaf.default)}')
    return '\n'.join(lines) + '\n'


def files():
    """Return {file name: text} of every generated file in config/."""
    return {f'{name}.yaml': (f'# {node_class(name).TITLE}\n{NOTE}\n'
                             + parameters_yaml(name, node_leaves(node_class(name))))
            for name in NODE_NAMES}


def main(argv=None):
    """Write the generated files into the directory given as the only argument."""
    args = sys.argv[1:] if argv is None else argv
    if len(args) != 1 or not os.path.isdir(args[0]):
        print('usage: python -m nnref.nodes.graph.config_files CONFIG_DIR', file=sys.stderr)
        return 2
    for name, text in files().items():
        with open(os.path.join(args[0], name), 'w', encoding='utf-8') as f:
            f.write(text)
    return 0


if __name__ == '__main__':
    sys.exit(main())
