"""`ac_run --composed`: one `ac_stack` process and the recorder, and the bag of the run.

A lockstep run of N steps publishes states 0 … N, each answered by one reference, one
command and one controller state, and one plant truth per state; a run of the separate
processes records exactly that (`test/ac_experiment/test_run_cli.py`), and so must the
composed one: each per-step stamp k·dt once, the plant info once, /clock on the same grid
from t_0 to t_N, and the analysis' regression check identical.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml

from ac_analysis.bag_reader import BagReader
from ac_analysis.run_data import load_run
from ac_common.interface import CLOCK_TOPIC, PLANT_INFO_TOPIC
from ac_common.stamps import stamp_to_ns
from ac_experiment.run_cli import main as ac_run

pytestmark = pytest.mark.ros  # ac_run starts the nodes

DURATION = 1.0
DT_NS = 1_000_000
STATES = int(DURATION * 1e9 / DT_NS) + 1  # states 0 … N, each answered
RUN = list(range(0, STATES * DT_NS, DT_NS))


@pytest.fixture(scope='module')
def composed(tmp_path_factory):
    out = tmp_path_factory.mktemp('bags')
    args = ['--duration', str(DURATION), '--out', str(out), '--name', 'composed', '--composed']
    assert ac_run(args) == 0
    return out / 'composed'


def topic_counts(bag) -> dict:
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    return {
        t['topic_metadata']['name']: t['message_count'] for t in info['topics_with_message_count']
    }


def test_the_run_was_one_stack_process_and_is_analysed(composed):
    metrics = json.loads((composed / 'metrics.json').read_text())['bags'][0]
    assert metrics['counts'] == {
        'joint_states': STATES,
        'reference': STATES,
        'effort_command': STATES,
        'controller_state': STATES,
    }
    assert all(v in (0, None) for v in metrics['missing'].values())
    assert metrics['regression']['identical'] and metrics['regression']['steps_compared'] == STATES
    logs = composed.parent / 'composed.log'
    # One process for the three nodes, beside the recorder and the crane's view.
    assert sorted(p.name for p in logs.iterdir()) == [
        'ac_markers.log',
        'ac_record.log',
        'ac_stack.log',
    ]


def test_every_step_of_the_run_is_in_the_bag_once(composed):
    run = load_run(composed)
    for name in ('joint_states', 'reference', 'effort_command', 'controller_state', 'plant_truth'):
        series = getattr(run, name)
        assert list(series.stamp_ns) == RUN and series.duplicates == 0, name
    counts = topic_counts(composed)
    assert counts[PLANT_INFO_TOPIC] == 1
    clock = [stamp_to_ns(m.message.clock) for m in BagReader(composed).messages([CLOCK_TOPIC])]
    assert clock == sorted(set(clock)) and clock[0] == 0 and clock[-1] == RUN[-1]
    assert np.all(np.asarray(clock) % DT_NS == 0), 'ticks on the plant grid'
