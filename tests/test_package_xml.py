"""package.xml declares what the package's code imports, and nothing it does not."""

import ast
from pathlib import Path
import sys
import xml.etree.ElementTree as ET

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / 'src' / 'nnref'
# Python modules that are not ROS packages -> their rosdep keys.
ROSDEP_KEYS = {'numpy': 'python3-numpy', 'yaml': 'python3-yaml',
               'matplotlib': 'python3-matplotlib', 'mcap': 'python3-mcap-pip',
               'mcap_ros2': 'python3-mcap-ros2-support-pip', 'distributed': 'python3-distributed',
               'numba': 'python3-numba', 'gymnasium': 'python3-gymnasium-pip'}
# Declared although no module imports it by name: the messages' own dependency.
INDIRECT = {'std_msgs'}
# The optional [rl] extra (requirements-rl.txt, PyPI names): imported by nnref/gym/sb3.py only,
# not a dependency of the package, so not declared.
OPTIONAL = {line.split('==')[0].strip().replace('-', '_')
            for line in (ROOT / 'requirements-rl.txt').read_text().splitlines()
            if line.strip() and not line.startswith('#')}


def _imported_modules():
    names = set()
    for path in (PACKAGE / 'nnref').rglob('*.py'):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                names |= {a.name.split('.')[0] for a in node.names}
            elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
                names.add(node.module.split('.')[0])
    return {n for n in names
            if n != 'nnref' and n not in sys.stdlib_module_names and n not in OPTIONAL}


def test_every_import_is_declared_and_every_declaration_used():
    declared = {e.text for e in ET.parse(PACKAGE / 'package.xml').getroot()
                if e.tag in ('depend', 'exec_depend')}
    needed = {ROSDEP_KEYS.get(name, name) for name in _imported_modules()}
    assert needed - declared == set(), 'imported but not in package.xml'
    assert declared - needed - INDIRECT == set(), 'in package.xml but not imported'
