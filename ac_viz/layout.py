"""What a Foxglove layout reads: its topics and message paths, resolved on messages (no ROS).

The layout (`config/foxglove/ac_adcbc.json`) is Foxglove's exported form: `configById`
holds each panel's settings.  A message path is a topic, then fields (`.name`), indices
(`[0]`, `[:]`), filters (`{key=="e_1"}`) and a trailing math modifier (`.@negative`);
`resolve_path` follows that subset on a decoded message, so a test can show that every
field the layout plots exists in a recorded bag.
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any, Dict, Iterator, List, Tuple

LAYOUT_PATH = Path(__file__).resolve().parent.parent / 'config' / 'foxglove' / 'ac_adcbc.json'

_TOPIC = re.compile(r'^(/[A-Za-z0-9_/]*[A-Za-z0-9_])')
_STEP = re.compile(
    r'\.@(?P<modifier>\w+)|\.(?P<field>\w+)|\[(?P<index>\d+|:)\]|'
    r'\{(?P<key>\w+)==(?P<quote>["\'])(?P<value>.*?)(?P=quote)\}'
)


class LayoutPathError(ValueError):
    """A message path outside the subset this module reads; the message quotes it."""


def load_layout(path: Path = LAYOUT_PATH) -> Dict[str, Any]:
    return json.loads(Path(path).read_text(encoding='utf-8'))


def layout_references(layout: Dict[str, Any]) -> Iterator[Tuple[str, str, str]]:
    """(panel id, topic, path after the topic) for every topic and path the panels name.

    A panel that names a topic only (the 3-D panel's topics, the diagnostics panel) gives
    an empty path.
    """
    for panel, config in layout['configById'].items():
        for series in config.get('paths', ()):
            topic, rest = split_path(series['value'])
            yield panel, topic, rest
        for topic in config.get('topics', {}):
            yield panel, topic, ''
        if 'topicToRender' in config:
            yield panel, config['topicToRender'], ''


def split_path(path: str) -> Tuple[str, str]:
    """('/topic', '.field…') of a message path."""
    match = _TOPIC.match(path)
    if match is None:
        raise LayoutPathError(f'message path {path!r} does not start with a topic')
    return match.group(1), path[match.end() :]


def parse_steps(rest: str) -> List[Tuple[str, Any]]:
    """The steps of a path after its topic, as (kind, argument) pairs."""
    steps: List[Tuple[str, Any]] = []
    pos = 0
    while pos < len(rest):
        match = _STEP.match(rest, pos)
        if match is None:
            raise LayoutPathError(f'cannot read {rest[pos:]!r} of the message path {rest!r}')
        if match.group('modifier'):
            steps.append(('modifier', match.group('modifier')))
        elif match.group('field'):
            steps.append(('field', match.group('field')))
        elif match.group('index'):
            index = match.group('index')
            steps.append(('index', None if index == ':' else int(index)))
        else:
            steps.append(('filter', (match.group('key'), match.group('value'))))
        pos = match.end()
    if any(kind == 'modifier' for kind, _ in steps[:-1]):
        raise LayoutPathError(f'a math modifier must come last in {rest!r}')
    return steps


def resolve_path(message: Any, rest: str) -> List[Any]:
    """The values the path `rest` selects in `message` (empty when nothing matches).

    Raises LayoutPathError naming a field that the message type does not have.
    """
    values = [message]
    for kind, arg in parse_steps(rest):
        if kind == 'field':
            missing = [v for v in values if not hasattr(v, arg)]
            if missing:
                raise LayoutPathError(f'{type(missing[0]).__name__} has no field {arg!r}')
            values = [getattr(v, arg) for v in values]
        elif kind == 'index':
            values = [x for v in values for x in (v if arg is None else list(v)[arg : arg + 1])]
        elif kind == 'filter':
            key, wanted = arg
            values = [v for v in values if str(getattr(v, key, None)) == wanted]
        # A modifier (@negative, …) maps numbers to numbers: what is selected stays.
    return values
