"""The bound is judged on the crane's true error; the measured one is shown beside it."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ac_analysis.run_data import RecordedRun, StampedSeries
from ac_analysis.summary import summarize


def _run(offset: float) -> RecordedRun:
    """A run whose readings are the truth plus `offset` on q1 (a biased sensor)."""
    stamps = np.arange(11, dtype=np.int64) * 1_000_000
    p = np.column_stack([np.linspace(0.1, 0.2, 11), np.full(11, 2.0)])
    q_true = p + np.array([0.01, -0.005])
    q_seen = q_true + np.array([offset, 0.0])
    zeros = np.zeros((11, 2))
    states = StampedSeries(stamps, {'position': q_seen, 'velocity': zeros, 'effort': zeros})
    ref = StampedSeries(stamps, {'position': p, 'velocity': zeros, 'acceleration': zeros})
    e = q_seen - p
    cs = StampedSeries(
        stamps[:-1],
        {'e_1': e[:-1, 0], 'e_2': e[:-1, 1], 'bound_1': np.full(10, 0.02),
         'bound_2': np.full(10, 0.01)},
    )  # fmt: skip
    truth = StampedSeries(stamps, {'q1': q_true[:, 0], 'q2': q_true[:, 1], 'M11': np.ones(11)})
    return RecordedRun(Path('x'), states, ref, None, cs, {}, truth)


def test_the_bound_is_judged_on_the_true_error_and_the_measured_one_is_beside_it():
    m = summarize(_run(offset=0.015))
    # True |e| = (0.01, 0.005) against ϑ = (0.02, 0.01): 0.5 each; measured e1 = 0.025: 1.25.
    assert np.allclose([j.max_bound_ratio for j in m.joints], [0.5, 0.5])
    assert m.error_source == '/ac/plant_truth - /ac/reference'
    measured = [j.max_bound_ratio for j in m.measured_joints]
    assert np.allclose(measured, [1.25, 0.5])
    doc = m.to_dict()
    assert doc['measured_joints'][0]['max_bound_ratio'] == measured[0]


def test_without_the_true_state_the_measured_error_is_judged():
    run = _run(offset=0.015)
    run.plant_truth = StampedSeries(run.plant_truth.stamp_ns, {'M11': np.ones(11)})
    m = summarize(run)
    assert m.measured_joints is None
    assert np.isclose(m.joints[0].max_bound_ratio, 1.25)
