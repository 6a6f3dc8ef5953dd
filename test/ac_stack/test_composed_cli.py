"""`--composed` of ac_run and ac_experiment reaches run_graph, and only when asked for.

run_graph is replaced by one that records the spec and fails the run, so nothing starts;
the composed command names each override's node, and the progress of a composed run is
read from the stack's log.
"""

from __future__ import annotations

import io
import sys
from pathlib import Path

import pytest

from ac_experiment import experiment_cli, run_cli
from ac_experiment.experiment_cli import Progress, bag_name
from ac_experiment.experiments import Run
from ac_experiment.graph import STACK_MODULE, GraphResult, stack_command


@pytest.fixture
def specs(monkeypatch):
    seen = []

    def record(spec, *args, **kwargs):
        seen.append(spec)
        return GraphResult({'ac_stack': 1}, 0.0, spec.log_dir)  # a failed run: no analysis

    monkeypatch.setattr(run_cli, 'run_graph', record)
    monkeypatch.setattr(experiment_cli, 'run_graph', record)
    return seen


@pytest.mark.parametrize('flag, composed', [([], False), (['--composed'], True)])
def test_ac_run_passes_composed(specs, tmp_path, flag, composed):
    out = ['--out', str(tmp_path), '--duration', '0.5']
    assert run_cli.main(out + flag) == 1
    assert [s.composed for s in specs] == [composed]


@pytest.mark.parametrize('flag, composed', [([], False), (['--composed'], True)])
def test_ac_experiment_passes_composed_for_every_run(specs, tmp_path, flag, composed):
    args = ['run', 'fig9', '--out', str(tmp_path), '--duration', '0.5', '--jobs', '1']
    assert experiment_cli.main(args + flag) == 1
    assert len(specs) == 4 and all(s.composed is composed for s in specs)


def test_the_composed_command_names_each_overrides_node():
    cmd = stack_command(Path('run.yaml'), {'ac_sim': {'duration': 6.0}}, wait_for_observers=1)
    assert cmd == [
        sys.executable,
        '-m',
        STACK_MODULE,
        '--wait-for-observers',
        '1',
        '--ros-args',
        '--params-file',
        'run.yaml',
        '-p',
        'ac_sim:duration:=6.0',
    ]


def test_the_progress_of_a_composed_run_comes_from_the_stack_log(tmp_path):
    run = Run('sec/a', 'A', 'sec', {})
    log = tmp_path / 'logs' / bag_name(run) / 'ac_stack.log'
    log.parent.mkdir(parents=True)
    log.write_text('[INFO] [ac_sim]: simulated 12.0 s of 60.0 s\n')
    composed = Progress(
        [run], tmp_path, {'sec/a': 60.0}, stream=io.StringIO(), plant_process='ac_stack'
    )
    separate = Progress([run], tmp_path, {'sec/a': 60.0}, stream=io.StringIO())
    assert composed.simulated(run) == 12.0 and separate.simulated(run) == 0.0
