"""Message definitions and type hashes as rosbag2 stores them (no rclpy import).

rosbag2 (`rosbag2_cpp::LocalMessageDefinitionSource::get_full_text`) builds the MCAP
schema of a type from the installed `.msg` files: the type's own text, then for every
dependency not yet written, depth first, a line of 80 `=`, a line `MSG: pkg/Type` and that
type's text.  Dependencies are the non-primitive field types found by a regular
expression, qualified with the package of the file they appear in and visited in sorted
order (a `std::set`).  This module reproduces that byte for byte, so a bag written here
carries the same schema as one written by `ros2 bag record`.

The type hash (`RIHS01_…`) is the one rosidl generated into `share/<pkg>/msg/<Type>.json`;
rosbag2 stores it as the channel's `topic_type_hash` and the topic's
`type_description_hash`.
"""

from __future__ import annotations

import functools
import importlib
import json
import os
import re
import sys
from pathlib import Path
from typing import List, Set, Tuple

DELIMITER = '=' * 80 + '\n'

# Same expressions as rosbag2_cpp's MSG_FIELD_TYPE_REGEX and PRIMITIVE_TYPES.
_FIELD_TYPE = re.compile(r'(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+')
_PRIMITIVES = frozenset(
    {
        'bool',
        'byte',
        'char',
        'float32',
        'float64',
        'int8',
        'uint8',
        'int16',
        'uint16',
        'int32',
        'uint32',
        'int64',
        'uint64',
        'string',
    }
)
_NAME = r'[a-zA-Z][a-zA-Z0-9_]*'
_TYPE_NAME = re.compile(rf'^({_NAME})/(?:({_NAME})/)?({_NAME})$')


class DefinitionNotFound(LookupError):
    """No installed .msg (or .json) file for a type."""


def split_type(type_name: str) -> Tuple[str, str, str]:
    """('pkg', 'msg', 'Type') from 'pkg/msg/Type' or 'pkg/Type' (rosbag2 accepts both)."""
    match = _TYPE_NAME.match(type_name)
    if match is None:
        raise DefinitionNotFound(f'type name {type_name!r} is not pkg/msg/Type')
    pkg, namespace, name = match.groups()
    return pkg, namespace or 'msg', name


def share_prefixes() -> List[Path]:
    """Install prefixes to search: AMENT_PREFIX_PATH, then this interpreter's prefix.

    The PyPI wheels install every package's share/ into the venv and do not set
    AMENT_PREFIX_PATH, so sys.prefix is the fallback.
    """
    prefixes = [Path(p) for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
    prefixes.append(Path(sys.prefix))
    return prefixes


def _find(pkg: str, namespace: str, name: str, extension: str) -> Path:
    for prefix in share_prefixes():
        path = prefix / 'share' / pkg / namespace / f'{name}{extension}'
        if path.is_file():
            return path
    raise DefinitionNotFound(f'no {pkg}/{namespace}/{name}{extension} under {share_prefixes()}')


@functools.lru_cache(maxsize=None)
def _msg_text(pkg: str, name: str) -> str:
    # newline='' keeps the file's bytes exactly, as rosbag2's istreambuf_iterator does.
    with open(_find(pkg, 'msg', name, '.msg'), encoding='utf-8', newline='') as f:
        return f.read()


def dependencies(text: str, package: str) -> List[str]:
    """Non-primitive field types of a .msg text as rosbag2 names them, sorted."""
    deps: Set[str] = set()
    for match in _FIELD_TYPE.finditer(text):
        field_type = match.group(1)
        if field_type in _PRIMITIVES:
            continue
        deps.add(field_type if '/' in field_type else f'{package}/{field_type}')
    return sorted(deps)


@functools.lru_cache(maxsize=None)
def message_definition(type_name: str) -> str:
    """The `ros2msg` schema text rosbag2 writes for `type_name` ('pkg/msg/Type')."""
    pkg, namespace, name = split_type(type_name)
    if namespace != 'msg':
        raise DefinitionNotFound(f'{type_name!r}: only msg types have .msg definitions')
    seen: Set[str] = set()

    def append(pkg: str, name: str) -> str:
        text = _msg_text(pkg, name)
        result = text
        for dep in dependencies(text, pkg):
            if dep in seen:
                continue
            seen.add(dep)
            dep_pkg, _, dep_name = split_type(dep)
            result += '\n' + DELIMITER + f'MSG: {dep}\n' + append(dep_pkg, dep_name)
        return result

    return append(pkg, name)


@functools.lru_cache(maxsize=None)
def type_hash(type_name: str) -> str:
    """The RIHS01 hash rosidl generated for `type_name` (share/<pkg>/msg/<Type>.json)."""
    pkg, namespace, name = split_type(type_name)
    with open(_find(pkg, namespace, name, '.json'), encoding='utf-8') as f:
        hashes = json.load(f)['type_hashes']
    full_name = f'{pkg}/{namespace}/{name}'
    for entry in hashes:
        if entry['type_name'] == full_name:
            return entry['hash_string']
    raise DefinitionNotFound(f'{full_name} has no entry in its type_hashes')


def message_class(type_name: str):
    """The Python message class for 'pkg/msg/Type' (or 'pkg/Type'); ImportError if absent."""
    parts = type_name.split('/')
    pkg, name = parts[0], parts[-1]
    namespace = parts[1] if len(parts) == 3 else 'msg'
    try:
        return getattr(importlib.import_module(f'{pkg}.{namespace}'), name)
    except (ImportError, AttributeError) as exc:
        raise ImportError(f'no Python module for {type_name}: {exc}') from None
