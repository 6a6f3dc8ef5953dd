"""Parameter specifications: one source for a node's declarations and the offline tools.

A node declares each `ParameterSpec` with a descriptor (description, range, read_only);
offline tools (the regression check, the experiment runner) read the same specs to turn
a params file into the same objects the node builds.  No ROS import.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Dict, Iterable, Mapping, Optional, Sequence, Tuple


@dataclass(frozen=True)
class ParameterSpec:
    """A parameter's name, default, meaning and admissible values."""

    name: str
    default: Any  # float, int, str, bool or a tuple of floats (fixed length)
    description: str
    low: float = -math.inf
    high: float = math.inf
    read_only: bool = True
    choices: Optional[Tuple[str, ...]] = None


class ParameterValueError(ValueError):
    """A parameter value breaks its rule; the message names the parameter and the rule."""


def check_value(spec: ParameterSpec, value: Any) -> Any:
    """Return `value` normalised to the spec's type, or raise ParameterValueError."""
    name, default = spec.name, spec.default
    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise ParameterValueError(f'parameter {name!r} must be true or false, got {value!r}')
        return value
    if isinstance(default, str):
        if not isinstance(value, str):
            raise ParameterValueError(f'parameter {name!r} must be a string, got {value!r}')
        if spec.choices and value not in spec.choices:
            raise ParameterValueError(
                f'parameter {name!r} = {value!r} must be one of: {", ".join(spec.choices)}')
        return value
    if isinstance(default, tuple):
        if isinstance(value, (str, bytes)) or not hasattr(value, '__len__'):
            raise ParameterValueError(f'parameter {name!r} must be a list of {len(default)} numbers, got {value!r}')
        if len(value) != len(default):
            raise ParameterValueError(
                f'parameter {name!r} needs {len(default)} values, got {len(value)}: {list(value)!r}')
        return tuple(_number(name, v, spec, f'[{i}]') for i, v in enumerate(value))
    if isinstance(default, int):
        if isinstance(value, bool) or not isinstance(value, int):
            raise ParameterValueError(f'parameter {name!r} must be an integer, got {value!r}')
        return int(_number(name, value, spec, ''))
    return _number(name, value, spec, '')


def _number(name: str, value: Any, spec: ParameterSpec, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ParameterValueError(f'parameter {name!r}{where} must be a number, got {value!r}')
    value = float(value)
    if not math.isfinite(value):
        raise ParameterValueError(f'parameter {name!r}{where} must be finite, got {value!r}')
    if not (spec.low <= value <= spec.high):
        raise ParameterValueError(
            f'parameter {name!r}{where} = {value!r} must be in [{spec.low}, {spec.high}]')
    return value


def resolve(specs: Iterable[ParameterSpec], overrides: Mapping[str, Any]) -> Dict[str, Any]:
    """Defaults updated by `overrides`, each checked; an unknown name is an error."""
    specs = list(specs)
    known = {s.name for s in specs}
    unknown = sorted(set(overrides) - known)
    if unknown:
        raise ParameterValueError(f'unknown parameter(s) {unknown!r}; known: {sorted(known)!r}')
    return {s.name: check_value(s, overrides.get(s.name, s.default)) for s in specs}


def node_parameters(params_file_data: Mapping[str, Any], node_name: str) -> Dict[str, Any]:
    """The `ros__parameters` of `node_name` in a parsed ROS 2 params YAML (`/**` also applies)."""
    out: Dict[str, Any] = {}
    for key in ('/**', node_name, '/' + node_name):
        section = params_file_data.get(key) or {}
        out.update(section.get('ros__parameters') or {})
    return out


def spec_table(specs: Sequence[ParameterSpec]) -> str:
    """A markdown table of the specs, for the README."""
    rows = ['| parameter | default | range | description |', '| --- | --- | --- | --- |']
    for s in specs:
        rng = ', '.join(s.choices) if s.choices else (
            '' if isinstance(s.default, (str, bool)) else f'[{s.low:g}, {s.high:g}]')
        rows.append(f'| `{s.name}` | `{s.default}` | {rng} | {s.description} |')
    return '\n'.join(rows)
