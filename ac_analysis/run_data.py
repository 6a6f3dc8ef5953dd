"""A recorded run as numpy arrays, one group per topic, keyed by header stamp.

Joints are matched by name; a stamp that repeats on a topic keeps its first message.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np

from ac_analysis.bag_reader import BagReader
from ac_common.interface import (
    CONTROLLER_STATE_STATUS,
    CONTROLLER_STATE_TOPIC,
    EFFORT_COMMAND_TOPIC,
    JOINT_NAMES,
    JOINT_STATES_TOPIC,
    PLANT_TRUTH_STATUS,
    PLANT_TRUTH_TOPIC,
    REFERENCE_TOPIC,
    joint_indices,
    pick,
)
from ac_common.stamps import stamp_to_ns
from ac_controller.state_fields import parse_state_values

ANALYSED_TOPICS = (
    JOINT_STATES_TOPIC,
    REFERENCE_TOPIC,
    EFFORT_COMMAND_TOPIC,
    CONTROLLER_STATE_TOPIC,
    PLANT_TRUTH_TOPIC,
)


@dataclass
class StampedSeries:
    """Rows in increasing stamp order; `columns` maps a field name to an (n, …) array."""

    stamp_ns: np.ndarray
    columns: Dict[str, np.ndarray]
    duplicates: int = 0

    def __len__(self) -> int:
        return len(self.stamp_ns)

    @property
    def time(self) -> np.ndarray:
        return self.stamp_ns / 1e9


@dataclass
class RecordedRun:
    """What the analysis needs from one bag; a topic absent from the bag is None."""

    path: Path
    joint_states: Optional[StampedSeries]  # position, velocity, effort
    reference: Optional[StampedSeries]  # position, velocity, acceleration
    effort_command: Optional[StampedSeries]  # effort
    controller_state: Optional[StampedSeries]  # one column per STATE_KEYS key
    skipped_topics: Dict[str, str] = field(default_factory=dict)
    plant_truth: Optional[StampedSeries] = (
        None  # one column per TRUTH_KEYS and TRUTH_STATE_KEYS key (ac_common.crane_model)
    )


def stamp_ns(header) -> int:
    return stamp_to_ns(header.stamp)


def _series(rows: List[Tuple[int, Dict[str, Sequence[float]]]]) -> Optional[StampedSeries]:
    if not rows:
        return None
    rows.sort(key=lambda r: r[0])  # stable: the first message of a repeated stamp stays first
    stamps = np.array([r[0] for r in rows], dtype=np.int64)
    keep = np.concatenate(([True], np.diff(stamps) != 0))
    kept = [r for r, k in zip(rows, keep) if k]
    columns = {name: np.array([r[1][name] for r in kept], dtype=float) for name in kept[0][1]}
    return StampedSeries(stamps[keep], columns, int(np.count_nonzero(~keep)))


def _joint_state_row(msg, fields: Sequence[str]) -> Dict[str, Tuple[float, ...]]:
    """The fields in JOINT_NAMES order; an empty array (JointState allows it) becomes NaN."""
    idx = joint_indices(list(msg.name), JOINT_NAMES)
    nan = (float('nan'),) * len(idx)
    return {f: pick(getattr(msg, f), idx, f) if len(getattr(msg, f)) else nan for f in fields}


def _reference_row(msg) -> Dict[str, Tuple[float, ...]]:
    if len(msg.points) != 1:
        raise ValueError(f'{REFERENCE_TOPIC} has {len(msg.points)} points, expected 1')
    idx = joint_indices(list(msg.joint_names), JOINT_NAMES)
    point = msg.points[0]
    return {
        'position': pick(point.positions, idx, 'positions'),
        'velocity': pick(point.velocities, idx, 'velocities'),
        'acceleration': pick(point.accelerations, idx, 'accelerations'),
    }


def _status_values(msg, name: str) -> Optional[Dict[str, float]]:
    for status in msg.status:
        if status.name == name:
            return parse_state_values((kv.key, kv.value) for kv in status.values)
    return None


def load_run(path: Path) -> RecordedRun:
    """Read the stack's topics of a bag into stamp-sorted arrays."""
    reader = BagReader(path)
    rows: Dict[str, list] = {t: [] for t in ANALYSED_TOPICS}
    for m in reader.messages(ANALYSED_TOPICS):
        msg = m.message
        if m.topic == JOINT_STATES_TOPIC:
            row = _joint_state_row(msg, ('position', 'velocity', 'effort'))
        elif m.topic == EFFORT_COMMAND_TOPIC:
            row = _joint_state_row(msg, ('effort',))
        elif m.topic == REFERENCE_TOPIC:
            row = _reference_row(msg)
        else:
            row = _status_values(
                msg,
                CONTROLLER_STATE_STATUS
                if m.topic == CONTROLLER_STATE_TOPIC
                else PLANT_TRUTH_STATUS,
            )
            if row is None:
                continue
        rows[m.topic].append((stamp_ns(msg.header), row))
    state_rows = rows[CONTROLLER_STATE_TOPIC]
    if state_rows:
        keys = set(state_rows[0][1])
        bad = next((s for s, r in state_rows if set(r) != keys), None)
        if bad is not None:
            raise ValueError(
                f'{path}: {CONTROLLER_STATE_TOPIC} at stamp {bad} ns has other keys than the first'
            )
    return RecordedRun(
        Path(path),
        _series(rows[JOINT_STATES_TOPIC]),
        _series(rows[REFERENCE_TOPIC]),
        _series(rows[EFFORT_COMMAND_TOPIC]),
        _series(state_rows),
        dict(reader.skipped),
        _series(rows[PLANT_TRUTH_TOPIC]),
    )
