"""`ac_experiment run` on a short experiment, end to end: processes, bags, report."""

import json

import pytest

from ac_experiment.experiment_cli import main


@pytest.mark.ros  # the runs start the nodes as processes
def test_runner_writes_bags_metrics_report_and_figures(tmp_path, capsys):
    assert main(['run', 'fig7_8', '--duration', '2', '--out', str(tmp_path), '--jobs', '2']) == 0
    out_dir = tmp_path / 'fig7_8'
    doc = json.loads((out_dir / 'metrics.json').read_text())
    assert [r['run_id'] for r in doc['runs']] == ['fig7_8/adcbc', 'fig7_8/acbc']
    for run in doc['runs']:
        assert run['counts']['joint_states'] == 2001
        assert run['regression']['identical']
    claims = doc['claims']['fig7_8']
    assert [c['check'] for c in claims] == ['inside_bound', 'leaves_bound', 'w_above']
    # 2 s are not the paper's 60 s: the verdicts are whatever was measured, but ADCBC
    # starts inside its bound and W is far from −1 this early.
    assert claims[0]['passed'] and claims[2]['passed']
    report = (out_dir / 'report.md').read_text()
    assert report.count('| PASS |') + report.count('| FAIL |') == 3
    for png in ('fig7.png', 'fig8a.png'):
        assert (out_dir / png).read_bytes()[:4] == b'\x89PNG'
        assert f'({png})' in report
    for bag in ('fig7_8__adcbc', 'fig7_8__acbc'):
        assert (out_dir / bag / 'metadata.yaml').is_file()
    assert 'claims PASS' in capsys.readouterr().out
    # Every file the run wrote is one --overwrite knows as its own; a user's file is not.
    from ac_experiment.experiment_cli import experiment_outputs
    from ac_experiment.experiments import load_experiment
    from ac_experiment.outputs import prepare

    written = sorted(p for p in out_dir.rglob('*') if p.is_file())
    (out_dir / 'notes.txt').write_text('mine')
    outputs = experiment_outputs(load_experiment('fig7_8'), out_dir)
    assert sorted(outputs.files) == written
    assert (
        main(['run', 'fig7_8', '--duration', '2', '--out', str(tmp_path)]) == 2
    )  # not without --overwrite
    prepare(outputs, True, '')
    assert [p.name for p in out_dir.iterdir()] == ['notes.txt']


def test_unknown_experiment_is_a_clear_error(tmp_path, capsys):
    assert main(['run', 'fig42', '--out', str(tmp_path)]) == 2
    assert 'fig42' in capsys.readouterr().err
