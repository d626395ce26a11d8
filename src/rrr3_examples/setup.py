"""Packaging of rrr3_examples (ament_python).

The plug-in law registers in the entry-point group ``rrr3_control.controllers`` (its name is the
mode: ``-p mode:=example_ctc``, ``mode: example_ctc``); its parameter schema ships as package data
(config/example_ctc.yaml, read with importlib.resources) and in share/rrr3_examples/config.
"""
from glob import glob

from setuptools import find_packages, setup

PACKAGE = 'rrr3_examples'

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    package_data={PACKAGE: ['config/*.yaml']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
        ('share/' + PACKAGE + '/config', sorted(glob(PACKAGE + '/config/*.yaml'))),
    ],
    install_requires=['setuptools'],
    zip_safe=False,
    maintainer='rrr3 cell team',
    maintainer_email='rrr3@example.com',
    description='Examples of extending the 3-RRR cell: example_ctc, a computed-torque PD '
                'registered as a controller plug-in.',
    license='Apache-2.0',
    entry_points={
        'rrr3_control.controllers': [
            'example_ctc = rrr3_examples.example_ctc:LAW',
        ],
        'console_scripts': [
            'foreign_pd = rrr3_examples.foreign_pd_node:main',
        ],
    },
)
