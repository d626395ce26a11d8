"""Packaging of rrr3_common (ament_python).

ROS-side helpers shared by the nodes of several packages (no config data of its own, no
executables). It sits below rrr3_sim, rrr3_control and rrr3_bringup in the dependency graph and
depends on none of them, so the simulator and the controller nodes need only this package, not each
other nor bringup.
"""
import os

from setuptools import find_packages, setup

PACKAGE = 'rrr3_common'

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        (os.path.join('share', PACKAGE), ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=False,
    maintainer='rrr3 cell team',
    maintainer_email='rrr3@example.com',
    description='ROS-side helpers shared by the nodes of rrr3_sim, rrr3_control and rrr3_bringup: '
                'typed ROS parameter declaration from the YAML dataclasses (descriptors, bounds, '
                'on-set validation), the graph QoS, sim-time stamps. No physics.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
        ],
    },
)
