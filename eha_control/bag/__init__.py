# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
rosbag2 MCAP bags of the topic contract: a crash-safe writer and a fast reader.

ROS-free: ``mcap``'s public writer writes (every CRC), the reader walks the file
with ``mcap`` and checks those CRCs, numpy decodes the CDR; ``rosbags`` gives
the Jazzy type definitions and reads the bags of other writers.
"""

from eha_control.bag.align import read_trajectory, trajectory_from_run
from eha_control.bag.reader import BagError, read_run
from eha_control.bag.writer import BagWriter

__all__ = ['BagError', 'BagWriter', 'read_run', 'read_trajectory', 'trajectory_from_run']
