"""Package definition of eha_control (ament_python)."""

from glob import glob

from setuptools import find_packages, setup

package_name = 'eha_control'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml') + glob('config/*.xml')),
        ('share/' + package_name + '/config/rigs', glob('config/rigs/*.yaml')),
        ('share/' + package_name + '/config/scenarios', glob('config/scenarios/*.yaml')),
        ('share/' + package_name + '/launch', glob('launch/*.py')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='eha_control maintainers',
    maintainer_email='eha-control@example.com',
    description='Finite-time disturbance-observer control (FTDO + FT-DOTC) of an '
                'electro-hydraulic actuator: rig model, controller, ROS 2 nodes, MCAP '
                'recording and offline analysis.',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'eha = eha_control.cli:main',
            'ftdotc_node = eha_control.nodes.ftdotc_node:main',
            'sim_node = eha_control.nodes.sim_node:main',
            'recorder_node = eha_control.nodes.recorder_node:main',
            'replay_node = eha_control.nodes.replay_node:main',
        ],
    },
)
