# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
Launch the simulated rig, the controller and the recorder on a lab machine.

Needs ``launch`` and ``launch_ros`` (part of /opt/ros/jazzy; not on PyPI, so
the ROS-free equivalent here is ``eha demo``)::

    ros2 launch eha_control eha.launch.py loop:=realtime bag:=runs/lab-1
    ros2 launch eha_control eha.launch.py sim:=false    # a real valve driver instead

The controller reads ``config/ftdotc.yaml`` (or ``params:=FILE``) and
configures and activates itself (``autostart``); ``ros2 lifecycle set
/eha/ftdotc_node deactivate`` commands the valve to 0 V.  The recorder runs only
when ``bag:=DIR`` names a directory (the default ``bag:=''`` records nothing).
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration, PythonExpression
from launch_ros.actions import LifecycleNode, Node


def generate_launch_description():
    """Return the three nodes; sim_node and recorder_node are optional."""
    share = get_package_share_directory('eha_control')
    loop = LaunchConfiguration('loop')
    namespace = LaunchConfiguration('namespace')
    bag = LaunchConfiguration('bag')
    lockstep = PythonExpression(["'", loop, "' == 'lockstep'"])
    return LaunchDescription([
        DeclareLaunchArgument('loop', default_value='realtime',
                              description='realtime (wall clock) or lockstep (sim time)'),
        DeclareLaunchArgument('namespace', default_value='/eha',
                              description='namespace of the nodes and so of their topics'),
        DeclareLaunchArgument('rig', default_value='paper',
                              description='rig name in config/rigs or a YAML path'),
        DeclareLaunchArgument('sim', default_value='true',
                              description='start sim_node (false: a real driver publishes)'),
        DeclareLaunchArgument('params',
                              default_value=os.path.join(share, 'config', 'ftdotc.yaml')),
        DeclareLaunchArgument('bag', default_value='',
                              description='bag directory to record to (empty: no recording)'),
        Node(package='eha_control', executable='sim_node', name='sim_node', output='screen',
             namespace=namespace, condition=IfCondition(LaunchConfiguration('sim')),
             parameters=[{'loop': loop, 'rig': LaunchConfiguration('rig')}]),
        LifecycleNode(package='eha_control', executable='ftdotc_node', name='ftdotc_node',
                      namespace=namespace, output='screen',
                      parameters=[LaunchConfiguration('params'),
                                  {'autostart': True, 'loop': loop, 'use_sim_time': lockstep}]),
        Node(package='eha_control', executable='recorder_node', name='recorder_node',
             namespace=namespace, output='screen',
             condition=IfCondition(PythonExpression(["'", bag, "' != ''"])),
             parameters=[{'bag': bag}]),
    ])
