"""Build script of the ament_python package nnref."""

from glob import glob
import os
import runpy

from setuptools import find_packages, setup

package_name = 'nnref'

# The graph's nodes are listed once, in nnref/lockstep/topics.py (standard library only: read
# here without importing nnref); each is the executable of its module nnref.nodes.<name>_node.
NODE_NAMES = runpy.run_path(os.path.join(os.path.dirname(os.path.abspath(__file__)), 'nnref',
                                         'lockstep', 'topics.py'))['NODE_NAMES']
TOOLS = {
    'graph': 'nnref.nodes.graph.in_process:main',
    'analyze': 'nnref.analysis.cli:main',
    'study': 'nnref.study.cli:main',
}
EXECUTABLES = {**{name: f'nnref.nodes.{name}_node:main' for name in NODE_NAMES}, **TOOLS}

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml')),
        ('share/' + package_name + '/config/scenarios', glob('config/scenarios/*.yaml')),
        ('share/' + package_name + '/config/studies', glob('config/studies/*.yaml')),
    ],
    install_requires=['setuptools'],
    zip_safe=False,
    maintainer='nnref maintainers',
    maintainer_email='maintainers@nnref.dev',
    description='Neural reference compensation for impedance force control (sealed controller).',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [f'{name} = {target}' for name, target in EXECUTABLES.items()],
    },
)
