"""The README: its first lines are the two commands; its tables are generated and current."""

import importlib.util
import json
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
README = (ROOT / 'README.md').read_text()


def load_updater():
    spec = importlib.util.spec_from_file_location(
        'update_readme', ROOT / 'scripts' / 'update_readme.py'
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope='module')
def updater():
    return load_updater()


def test_generated_sections_are_current(updater):
    assert updater.updated(README) == README, 'run scripts/update_readme.py'


@pytest.mark.parametrize('name', ['parameters', 'results', 'speed'])
def test_every_table_stands_between_its_markers(name):
    begin, end = f'<!-- {name}:begin -->', f'<!-- {name}:end -->'
    assert README.count(begin) == 1 and README.count(end) == 1
    body = README[README.index(begin) + len(begin) : README.index(end)]
    assert '| --- |' in body


def test_the_results_are_those_of_every_run_of_the_paper_experiment(updater):
    """The committed summary is of the experiment as configured now: its runs, in its order."""
    from ac_experiment.experiments import load_experiment
    from ac_experiment.report import sections

    summary = json.loads(updater.PAPER_METRICS.read_text())
    experiment = load_experiment(summary['experiment'])
    assert [r['run_id'] for r in summary['runs']] == [r.run_id for r in experiment.runs]
    assert len(summary['claims']) == sum(len(s.claims) for s in sections(experiment)), (
        're-run ac_experiment run paper and scripts/update_readme.py --paper-metrics'
    )


def test_the_benchmark_json_holds_every_figure(updater):
    bench = json.loads(updater.BENCHMARK.read_text())
    assert all(row(bench) for row in updater.SPEED_ROWS), (
        'run benchmarks/benchmark.py --json with every figure'
    )
    for key, target in bench['targets'].items():
        low, high, value = target['min'], target['max'], bench['figures'][key]
        assert target['met'] == (
            (low is None or value >= low) and (high is None or value <= high)
        ), key


def synthetic_metrics(updater):
    """A metrics.json of the paper experiment as ac_experiment writes it, one run failed."""
    from ac_experiment.experiments import load_experiment

    experiment = load_experiment('paper')
    joint = {
        'joint': 'j',
        'max_bound_ratio': 0.5,
        'first_bound_crossing_s': None,
        'rms_error_deg': 0.25,
        'max_abs_u_Nm': 1e5,
        'chattering_Nm_per_s': 10.0,
        'max_abs_error_rad': 0.0,
    }
    entry = {
        'duration_s': 60.0,
        'wall_time_s': 90.0,
        'joints': [joint, dict(joint, max_bound_ratio=1.25, first_bound_crossing_s=40.0)],
        'alpha_range': {'alpha_1': {'min': 0.1, 'max': 0.3}, 'alpha_2': {'min': 0.1, 'max': 0.2}},
        'assumption_w': {'min': -0.1, 'max': 0.02, 'time_of_min_s': 3.0},
        'regression': {'identical': True, 'max_abs_diff_Nm': [0.0, 0.0]},
    }
    first = experiment.runs[0].run_id
    return {
        'experiment': 'paper',
        'runs': [None] + [entry] * (len(experiment.runs) - 1),
        'claims': {
            'fig5_6': [
                {'check': 'inside_bound', 'paper': 'a | b', 'passed': False, 'measured': 'x'}
            ]
        },
        'failures': {first: 'processes with a non-zero exit'},
    }


def test_the_summary_keeps_what_the_tables_need(updater):
    summary = updater.paper_summary(synthetic_metrics(updater))
    failed, run = summary['runs'][0], summary['runs'][1]
    assert failed['failed'] == 'processes with a non-zero exit'
    assert (
        run['alpha_max'] == 0.3
        and run['w_range'] == [-0.1, 0.02]
        and run['regression_identical'] is True
    )
    assert [j['max_bound_ratio'] for j in run['joints']] == [0.5, 1.25]
    section = updater.results_section(summary)
    assert '0 of 1 claims PASS' in section and '| a \\| b | **FAIL** | x |' in section
    assert 'run failed' in section
    assert (
        '**1.250**' in section and '| 40.00 |' in section
    )  # a ratio ≥ 1 stands out; when it was left
    assert '| 1.00e5 | 2.0e1 |' in section  # max |u1|; TV(u) is the sum over both joints


def test_readme_starts_with_the_two_commands():
    head = README.splitlines()[:6]
    assert any(line.startswith('scripts/demo.sh') for line in head)
    assert any(line.startswith('scripts/test.sh') for line in head)
