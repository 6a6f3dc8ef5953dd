"""rosbag2 metadata in rosbag2 Jazzy's exact text (metadata version 9; no rclpy import).

Two texts must agree for every topic, or readers disagree about the bag: the MCAP
channel's `offered_qos_profiles` and `topic_type_hash`, and the topic's entry in
metadata.yaml (the `rosbags` reader silently drops a topic whose QoS or hash differ).
Both are generated here from one `OfferedQos` list.

Formats copied from rosbag2 Jazzy (`rosbag2_storage/qos.cpp`, `yaml.hpp`):

- QoS policies are written as rmw strings from version 9 on (`keep_last`, `reliable`,
  `transient_local`, `automatic`, `unknown` …; version 8, as in the Rolling sample bags,
  wrote integers), durations as `sec`/`nsec`.
- The channel metadata holds `YAML::Dump` of the profile list (a string); metadata.yaml
  holds the same list as a YAML sequence (version 9 changed it from a string).
- metadata.yaml and the MCAP `rosbag2` metadata record (`serialized_metadata`) are the
  `BagMetadata` node in yaml-cpp's block style, keys in rosbag2's order.
"""

from __future__ import annotations

import dataclasses
import re
from typing import Any, Dict, List, Mapping, Optional, Sequence

import yaml

METADATA_VERSION = 9
ROS_DISTRO = 'jazzy'
STORAGE_IDENTIFIER = 'mcap'
# rosbag2 writes this when a bag has no message (see the sample's opening record).
NO_START = 9223372036854775807
# RMW_DURATION_INFINITE as rosbag2 writes it.
INFINITE = (9223372036, 854775807)

# rmw_qos_*_policy_t integer values -> the strings rosbag2 writes since metadata version 9.
_HISTORY = {0: 'system_default', 1: 'keep_last', 2: 'keep_all', 3: 'unknown'}
_RELIABILITY = {
    0: 'system_default',
    1: 'reliable',
    2: 'best_effort',
    3: 'unknown',
    4: 'best_available',
}
_DURABILITY = {
    0: 'system_default',
    1: 'transient_local',
    2: 'volatile',
    3: 'unknown',
    4: 'best_available',
}
_LIVELINESS = {
    0: 'system_default',
    1: 'automatic',
    2: 'manual_by_node',
    3: 'manual_by_topic',
    4: 'unknown',
    5: 'best_available',
}


@dataclasses.dataclass(frozen=True)
class OfferedQos:
    """One publisher's offered QoS, policies as rmw strings, durations as (sec, nsec)."""

    history: str = 'unknown'
    depth: int = 0
    reliability: str = 'reliable'
    durability: str = 'volatile'
    deadline: tuple = INFINITE
    lifespan: tuple = INFINITE
    liveliness: str = 'automatic'
    liveliness_lease_duration: tuple = INFINITE
    avoid_ros_namespace_conventions: bool = False

    def to_node(self) -> Dict[str, Any]:
        """The mapping rosbag2's `convert<Rosbag2QoS>::encode` builds (same key order)."""

        def duration(d):
            return {'sec': int(d[0]), 'nsec': int(d[1])}

        return {
            'history': self.history,
            'depth': int(self.depth),
            'reliability': self.reliability,
            'durability': self.durability,
            'deadline': duration(self.deadline),
            'lifespan': duration(self.lifespan),
            'liveliness': self.liveliness,
            'liveliness_lease_duration': duration(self.liveliness_lease_duration),
            'avoid_ros_namespace_conventions': bool(self.avoid_ros_namespace_conventions),
        }

    @classmethod
    def from_node(cls, node: Mapping[str, Any]) -> 'OfferedQos':
        """Parse one profile of any metadata version (integers up to 8, strings from 9)."""

        def policy(value, names):
            return names.get(value, 'unknown') if isinstance(value, int) else str(value)

        def duration(d):
            return (int(d['sec']), int(d['nsec']))

        return cls(
            history=policy(node['history'], _HISTORY),
            depth=int(node['depth']),
            reliability=policy(node['reliability'], _RELIABILITY),
            durability=policy(node['durability'], _DURABILITY),
            deadline=duration(node['deadline']),
            lifespan=duration(node['lifespan']),
            liveliness=policy(node['liveliness'], _LIVELINESS),
            liveliness_lease_duration=duration(node['liveliness_lease_duration']),
            avoid_ros_namespace_conventions=bool(node['avoid_ros_namespace_conventions']),
        )


def qos_to_channel_text(profiles: Sequence[OfferedQos]) -> str:
    """Channel metadata `offered_qos_profiles`: rosbag2's `serialize_rclcpp_qos_vector`."""
    return emit([p.to_node() for p in profiles])


def qos_from_text(text: str) -> List[OfferedQos]:
    """Profiles from a channel's `offered_qos_profiles` (any rosbag2 version)."""
    if not text.strip():
        return []
    return [OfferedQos.from_node(n) for n in (yaml.safe_load(text) or [])]


@dataclasses.dataclass
class TopicInfo:
    """What metadata.yaml says about one topic."""

    name: str
    type: str
    type_hash: str
    offered_qos: List[OfferedQos]
    message_count: int = 0
    serialization_format: str = 'cdr'

    def to_node(self) -> Dict[str, Any]:
        return {
            'topic_metadata': {
                'name': self.name,
                'type': self.type,
                'serialization_format': self.serialization_format,
                'offered_qos_profiles': [p.to_node() for p in self.offered_qos],
                'type_description_hash': self.type_hash,
            },
            'message_count': int(self.message_count),
        }


def bag_metadata_node(
    file_name: str,
    topics: Sequence[TopicInfo],
    message_count: int,
    start_ns: Optional[int],
    end_ns: Optional[int],
    custom_data: Optional[Mapping[str, str]] = None,
) -> Dict[str, Any]:
    """rosbag2's `BagMetadata` node for a one-file bag, keys in rosbag2's order.

    With no message, starting_time is int64 max and duration 0, as rosbag2 writes.
    """
    if message_count == 0 or start_ns is None or end_ns is None:
        start, duration = NO_START, 0
    else:
        start, duration = int(start_ns), int(end_ns - start_ns)
    return {
        'version': METADATA_VERSION,
        'storage_identifier': STORAGE_IDENTIFIER,
        'duration': {'nanoseconds': duration},
        'starting_time': {'nanoseconds_since_epoch': start},
        'message_count': int(message_count),
        'topics_with_message_count': [t.to_node() for t in topics],
        'compression_format': '',
        'compression_mode': '',
        'relative_file_paths': [file_name],
        'files': [
            {
                'path': file_name,
                'starting_time': {'nanoseconds_since_epoch': start},
                'duration': {'nanoseconds': duration},
                'message_count': int(message_count),
            }
        ],
        'custom_data': dict(custom_data) if custom_data else None,
        'ros_distro': ROS_DISTRO,
    }


def metadata_yaml_text(node: Mapping[str, Any]) -> str:
    """metadata.yaml: the BagMetadata node under `rosbag2_bagfile_information`."""
    return emit({'rosbag2_bagfile_information': node}) + '\n'


# --- a yaml-cpp style block emitter -------------------------------------------------------

_PLAIN = re.compile(r'^[A-Za-z0-9_/][A-Za-z0-9_./-]*$')
_RESERVED = {'true', 'false', 'yes', 'no', 'on', 'off', 'null', '~', 'y', 'n'}


def _scalar(value: Any) -> str:
    if value is None:
        return '~'
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, int):
        return str(value)
    text = str(value)
    if _PLAIN.match(text) and text.lower() not in _RESERVED and not _looks_numeric(text):
        return text
    return '"' + text.replace('\\', '\\\\').replace('"', '\\"').replace('\n', '\\n') + '"'


def _looks_numeric(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _is_collection(value: Any) -> bool:
    return isinstance(value, (dict, list, tuple))


def _lines(value: Any, indent: int) -> List[str]:
    """Block lines of a non-empty collection, each starting at column `indent`."""
    pad = ' ' * indent
    out: List[str] = []
    if isinstance(value, dict):
        for key, item in value.items():
            if _is_collection(item) and item:
                out.append(f'{pad}{key}:')
                out.extend(_lines(item, indent + 2))
            elif _is_collection(item):
                out.append(f'{pad}{key}:')
                out.append(f'{pad}  {"{}" if isinstance(item, dict) else "[]"}')
            else:
                out.append(f'{pad}{key}: {_scalar(item)}')
        return out
    for item in value:
        if _is_collection(item) and item:
            inner = _lines(item, indent + 2)
            out.append(f'{pad}- {inner[0][indent + 2 :]}')
            out.extend(inner[1:])
        elif _is_collection(item):
            out.append(f'{pad}- {"{}" if isinstance(item, dict) else "[]"}')
        else:
            out.append(f'{pad}- {_scalar(item)}')
    return out


def emit(value: Any) -> str:
    """`YAML::Dump` of a node built from dicts, lists and scalars (no trailing newline)."""
    if _is_collection(value) and not value:
        return '{}' if isinstance(value, dict) else '[]'
    if not _is_collection(value):
        return _scalar(value)
    return '\n'.join(_lines(value, 0))
