"""Packaging of rrr3_control (ament_python).

Config YAML (config/*.yaml and its subfolders, e.g. config/scenarios/) ships twice: as package data
inside the Python package (loaded with importlib.resources) and in share/rrr3_control/config (found
through the ament index, as ROS tools expect). Executables land in lib/rrr3_control/ (setup.cfg),
where `ros2 run rrr3_control <exe>` looks.
"""
import os
from glob import glob

from setuptools import find_packages, setup

PACKAGE = 'rrr3_control'


def config_data_files() -> list[tuple[str, list[str]]]:
    """share/<pkg>/config/... entries mirroring <pkg>/config/ (every folder's *.yaml)."""
    entries = []
    for folder, _dirs, _files in sorted(os.walk(os.path.join(PACKAGE, 'config'))):
        yamls = sorted(glob(os.path.join(folder, '*.yaml')))
        if yamls:
            rel = os.path.relpath(folder, PACKAGE)
            entries.append((os.path.join('share', PACKAGE, rel), yamls))
    return entries


setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    package_data={PACKAGE: ['config/*.yaml', 'config/**/*.yaml']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        (os.path.join('share', PACKAGE), ['package.xml']),
    ] + config_data_files(),
    install_requires=['setuptools'],
    zip_safe=False,
    maintainer='rrr3 cell team',
    maintainer_email='rrr3@example.com',
    description='Controllers of the 3-RRR cell: butterfly trajectory, RAC, fuzzy PD with two-level '
                'tuning, AFC (pure core) and the trajectory and controller nodes (ROS shell).',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'trajectory = rrr3_control.trajectory_main:main',
            'controller = rrr3_control.controller_node:main',
        ],
        # the controller registry (rrr3_control.registry): the built-in modes register as any
        # plug-in does
        'rrr3_control.controllers': [
            'rac = rrr3_control.builtin_modes:RAC',
            'flrac = rrr3_control.builtin_modes:FLRAC',
            'flrac_afc = rrr3_control.builtin_modes:FLRAC_AFC',
            'rac_afc = rrr3_control.builtin_modes:RAC_AFC',
            'flrac_aafc = rrr3_control.builtin_modes:FLRAC_AAFC',
            'rac_aafc = rrr3_control.builtin_modes:RAC_AAFC',
        ],
    },
)
