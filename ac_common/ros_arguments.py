"""The parameters a ROS command line sets for one node (no rclpy import).

rclpy keeps the overrides it read from `-p` and `--params-file` without a public getter;
this reads the same public data, the command line and the files it names, so a node can
tell whether the user set a parameter (`use_sim_time`) and which names are unknown.
"""

from __future__ import annotations

from typing import Any, Dict, Iterator, Mapping, Optional, Sequence, Tuple

import yaml

from ac_common.parameter_spec import ParamsFileError, node_parameters
from ac_common.params_file import END_ROS_ARGS, PARAMS_FILE, ROS_ARGS

PARAM_FLAGS = ('-p', '--param')
ASSIGN = ':='


def _ros_arguments(argv: Sequence[str]) -> Iterator[Tuple[str, Optional[str]]]:
    """(flag, its argument) for `-p` and `--params-file` inside `--ros-args … [--]`."""
    tokens = list(argv)
    in_ros_args = False
    for i, token in enumerate(tokens):
        if token == ROS_ARGS:
            in_ros_args = True
        elif token == END_ROS_ARGS:
            in_ros_args = False
        elif in_ros_args and (token in PARAM_FLAGS or token == PARAMS_FILE):
            yield token, tokens[i + 1] if i + 1 < len(tokens) else None


def _flatten(values: Mapping[str, Any], prefix: str = '') -> Dict[str, Any]:
    """Nested parameter mappings as dotted names, as rcl reads them."""
    out: Dict[str, Any] = {}
    for key, value in values.items():
        name = f'{prefix}{key}'
        if isinstance(value, dict):
            out.update(_flatten(value, name + '.'))
        else:
            out[name] = value
    return out


def _file_values(path: str, node_name: str) -> Dict[str, Any]:
    """What a params file sets for `node_name` (`/**`, `name`, `/name`); {} if unreadable.

    An unreadable file never gets here in a node: `params_file.command_line_problem`
    refuses it before rclpy starts.
    """
    try:
        with open(path, encoding='utf-8') as stream:
            data = yaml.safe_load(stream)
        return _flatten(node_parameters(data, node_name)) if isinstance(data, dict) else {}
    except (OSError, UnicodeDecodeError, yaml.YAMLError, ParamsFileError):
        return {}


def _param_value(assignment: str, node_name: str) -> Optional[Tuple[str, Any]]:
    """(name, value) of `name:=value` or `node:name:=value` for this node, else None."""
    if ASSIGN not in assignment:
        return None
    target, text = assignment.split(ASSIGN, 1)
    node, _, name = target.rpartition(':')
    if node and node.lstrip('/') != node_name:
        return None
    try:
        value = yaml.safe_load(text)
    except yaml.YAMLError:
        value = text
    return name, value


def command_line_overrides(argv: Sequence[str], node_name: str) -> Dict[str, Any]:
    """{name: value} that `--params-file` and `-p` on `argv` set for `node_name`.

    Parameters
    ----------
    argv
        A process's command line (the arguments rclpy was initialised with).
    node_name
        The node's name, as its params file sections name it.

    Returns
    -------
    dict
        The values in command line order, a later one replacing an earlier one, as rcl
        applies them.  Node-name remapping (`-r __node:=…`) is not followed.
    """
    out: Dict[str, Any] = {}
    for flag, argument in _ros_arguments(argv):
        if argument is None:
            continue
        if flag == PARAMS_FILE:
            out.update(_file_values(argument, node_name))
        else:
            assigned = _param_value(argument, node_name)
            if assigned is not None:
                out[assigned[0]] = assigned[1]
    return out
