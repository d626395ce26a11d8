"""Packaging of rrr3_testing (ament_python).

The pytest plugin registers in the entry-point group ``pytest11`` (pytest loads it in every
session of an environment where the package is installed; ``-p no:rrr3_testing`` leaves it out).
Importing the plugin imports neither rclpy nor the cell: the fixtures do, when a test uses them.
"""
from setuptools import find_packages, setup

PACKAGE = 'rrr3_testing'

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=False,
    maintainer='rrr3 cell team',
    maintainer_email='rrr3@example.com',
    description='Testing one\'s own controller on the 3-RRR cell: run_cell_in_process and the '
                'pytest plugin rrr3_testing (fixture rrr3_cell).',
    license='Apache-2.0',
    entry_points={
        'pytest11': [
            'rrr3_testing = rrr3_testing.plugin',
        ],
    },
)
