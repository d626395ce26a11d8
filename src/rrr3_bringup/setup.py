"""Packaging of rrr3_bringup (ament_python).

Config YAML (config/*.yaml and its subfolders, e.g. config/scenarios/) ships twice: as package data
inside the Python package (loaded with importlib.resources) and in share/rrr3_bringup/config (found
through the ament index, as ROS tools expect). Executables land in lib/rrr3_bringup/ (setup.cfg),
where `ros2 run rrr3_bringup <exe>` looks.
"""
import os
from glob import glob

from setuptools import find_packages, setup

PACKAGE = 'rrr3_bringup'


def config_data_files() -> list[tuple[str, list[str]]]:
    """share/<pkg>/config/... entries mirroring <pkg>/config/ (every folder's *.yaml, and the
    Foxglove layout *.json)."""
    entries = []
    for folder, _dirs, _files in sorted(os.walk(os.path.join(PACKAGE, 'config'))):
        yamls = sorted(glob(os.path.join(folder, '*.yaml')) + glob(os.path.join(folder, '*.json')))
        if yamls:
            rel = os.path.relpath(folder, PACKAGE)
            entries.append((os.path.join('share', PACKAGE, rel), yamls))
    return entries


setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    package_data={PACKAGE: ['config/*.yaml', 'config/**/*.yaml', 'config/*.json']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        (os.path.join('share', PACKAGE), ['package.xml']),
        (os.path.join('share', PACKAGE, 'launch'), sorted(glob('launch/*.py'))),
    ] + config_data_files(),
    install_requires=['setuptools'],
    zip_safe=False,
    maintainer='rrr3 cell team',
    maintainer_email='rrr3@example.com',
    description='Bring-up of the 3-RRR cell: the runners (one-process cell, cell_processes, '
                'reproduce, report, compare, sweep) and the launch file.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'cell = rrr3_bringup.cell:main',
            'cell_processes = rrr3_bringup.cell_processes:main',
            'compare = rrr3_bringup.compare:main',
            'report = rrr3_bringup.report:main',
            'reproduce = rrr3_bringup.reproduce:main',
            'sweep = rrr3_bringup.sweep:main',
            'play = rrr3_bringup.play:main',
        ],
    },
)
