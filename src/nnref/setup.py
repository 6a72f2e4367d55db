"""Build script of the ament_python package nnref."""

from glob import glob

from setuptools import find_packages, setup

package_name = 'nnref'

EXECUTABLES = {
    'plant': 'nnref.nodes.plant_node:main',
    'controller': 'nnref.nodes.controller_node:main',
    'trajectory': 'nnref.nodes.trajectory_node:main',
    'compensator': 'nnref.nodes.compensator_node:main',
    'recorder': 'nnref.nodes.recorder_node:main',
    'graph': 'nnref.nodes.graph.in_process:main',
    'analyze': 'nnref.analysis.cli:main',
    'study': 'nnref.study.cli:main',
}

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
