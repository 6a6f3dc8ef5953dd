"""The topics the viewers add to the stack's (no ROS import)."""

from __future__ import annotations

from typing import Dict

from ac_common.interface import STACK_TOPICS

CRANE_MARKERS_TOPIC = '/ac/crane_markers'
CRANE_MARKERS_TYPE = 'visualization_msgs/msg/MarkerArray'

# What a run records and the live view streams: the stack's topics and the crane in 3-D.
VIEW_TOPICS: Dict[str, str] = {**STACK_TOPICS, CRANE_MARKERS_TOPIC: CRANE_MARKERS_TYPE}
