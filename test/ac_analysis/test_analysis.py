"""Metrics, regression check, plot and CLI on bags of offline closed-loop runs.

Expected values are computed here from the simulation's own arrays (ClosedLoopResult),
not taken from the analysis code.  /ac/controller_state exists for the N answered
states t_0 … t_{N−1}; q − P from /joint_states and /ac/reference covers all N + 1.
"""

import json

import matplotlib.image
import matplotlib.pyplot as plt
import numpy as np
import pytest
import yaml
from analysis_bags import SAMPLES, STEPS, degrees

from ac_analysis.analyze import main
from ac_analysis.plots import comparison_figure
from ac_analysis.regression import controller_parameters, regression_check
from ac_analysis.run_data import load_run
from ac_analysis.summary import summarize, tracking
from ac_common.interface import JOINT_NAMES
from ac_common.parameter_spec import resolve
from ac_controller.parameters import CONTROLLER_SPECS, build_bound

DT = 1e-3


def expected_joint_metrics(result, rows):
    """The metrics' definitions applied to the simulation arrays over `rows` states."""
    e = (result.position - result.reference)[rows]
    bound = result.bound[rows]
    u = result.effort
    return {
        'max_bound_ratio': np.max(np.abs(e) / bound, axis=0),
        'max_abs_error_deg': degrees(np.max(np.abs(e), axis=0)),
        'rms_error_rad': np.sqrt(np.mean(e**2, axis=0)),
        'rms_error_deg': degrees(np.sqrt(np.mean(e**2, axis=0))),
        'final_error_rad': e[-1],
        'final_error_deg': degrees(e[-1]),
        'max_abs_u_Nm': np.max(np.abs(u), axis=0),
        'chattering_Nm_per_s': np.sum(np.abs(np.diff(u, axis=0)), axis=0) / ((len(u) - 1) * DT),
    }


def assert_metrics(joints, expected):
    for key, values in expected.items():
        got = [j[key] for j in joints]
        assert got == pytest.approx(list(values), rel=1e-12, abs=1e-15), key


def write_params(path, section='ac_controller', **values):
    path.write_text(yaml.safe_dump({section: {'ros__parameters': values}}))
    return path


def test_metrics_from_the_controller_state_match_the_simulation(nominal_bag, nominal_run):
    m = summarize(load_run(nominal_bag)).to_dict()
    assert m['error_source'] == m['bound_source'] == '/ac/controller_state'
    assert [j['joint'] for j in m['joints']] == list(JOINT_NAMES)
    assert_metrics(m['joints'], expected_joint_metrics(nominal_run, slice(0, STEPS)))
    assert [j['first_bound_crossing_s'] for j in m['joints']] == [None, None]
    lo, hi = nominal_run.alpha.min(axis=0), nominal_run.alpha.max(axis=0)
    assert m['alpha_range'] == {
        f'alpha_{i + 1}': {
            'min': pytest.approx(lo[i], rel=1e-15),
            'max': pytest.approx(hi[i], rel=1e-15),
        }
        for i in range(3)
    }
    assert m['counts'] == {
        'joint_states': STEPS + 1,
        'reference': STEPS + 1,
        'effort_command': STEPS,
        'controller_state': STEPS,
    }
    assert m['missing'] == {
        'reference': 0,
        'effort_command': 0,
        'controller_state': 0,
        'state_steps': 0,
    }
    assert m['duration_s'] == pytest.approx((STEPS - 1) * DT)


def test_without_controller_state_the_error_is_q_minus_p_and_the_bound_comes_from_params(
    plain_bag, nominal_run
):
    run = load_run(plain_bag)
    unbounded = summarize(run).to_dict()
    assert unbounded['bound_source'] is None and unbounded['alpha_range'] is None
    assert [j['max_bound_ratio'] for j in unbounded['joints']] == [None, None]
    expected = expected_joint_metrics(nominal_run, slice(None))
    del expected['max_bound_ratio']
    assert_metrics(unbounded['joints'], expected)

    bounded = summarize(run, build_bound(resolve(CONTROLLER_SPECS, {}))).to_dict()
    assert bounded['bound_source'] == 'params'
    assert_metrics(bounded['joints'], expected_joint_metrics(nominal_run, slice(None)))


def test_first_crossing_of_a_bound_that_shrinks_faster_than_the_error(
    plain_bag, nominal_run, tmp_path
):
    # ϑ(t) = (ϑ0 − ϑ∞) e^(−λt) + ϑ∞ (Eq. 8) with λ = 5 /s and ϑ∞ = 0.05°: the error,
    # which starts at (5°, 3°) and decays more slowly, leaves it within the first second.
    params = write_params(
        tmp_path / 'tight.yaml', bound_decay_rate=[5.0, 5.0], bound_final_deg=[0.05, 0.05]
    )
    t = nominal_run.time
    theta_deg = (np.array([10.0, 8.0]) - 0.05) * np.exp(-5.0 * t[:, None]) + 0.05
    outside = degrees(np.abs(nominal_run.error)) >= theta_deg
    expected = [t[np.argmax(outside[:, i])] for i in range(2)]
    assert outside.any(axis=0).all() and all(0.0 < x < 1.0 for x in expected)

    bound = build_bound(resolve(CONTROLLER_SPECS, controller_parameters(params)))
    m = summarize(load_run(plain_bag), bound).to_dict()
    assert [j['first_bound_crossing_s'] for j in m['joints']] == pytest.approx(expected)
    assert all(j['max_bound_ratio'] > 1.0 for j in m['joints'])


def test_regression_is_exactly_zero_for_the_recording_controller(nominal_bag):
    result = regression_check(load_run(nominal_bag), {})
    assert result.max_abs_diff_Nm == (0.0, 0.0)
    assert result.steps_compared == STEPS and result.steps_fed == STEPS + 1
    assert result.identical


@pytest.mark.parametrize(
    'override', [{'kappa': 0.2}, {'adaptation_gain': 0.2}, {'servo_gain': [5.0, 6.0]}]
)
def test_regression_differs_for_a_changed_gain(nominal_bag, override):
    result = regression_check(load_run(nominal_bag), override)
    assert result.max_abs_diff_Nm[0] > 0.0 or result.max_abs_diff_Nm[1] > 0.0
    assert not result.identical


def test_params_file_sections_and_node_only_parameters(tmp_path):
    both = tmp_path / 'p.yaml'
    both.write_text(
        yaml.safe_dump(
            {
                '/**': {'ros__parameters': {'use_sim_time': True, 'kappa': 0.3}},
                'ac_controller': {'ros__parameters': {'phi': 0.02}},
                'ac_sim': {'ros__parameters': {'dt': 0.001}},
            }
        )
    )
    assert controller_parameters(both) == {'kappa': 0.3, 'phi': 0.02}
    assert controller_parameters(None) == {}


def test_comparison_figure_overlays_every_run(nominal_bag, stiff_bag):
    runs = [load_run(nominal_bag), load_run(stiff_bag)]
    fig = comparison_figure(runs, [tracking(r) for r in runs], ['κ = 0.1', 'κ = 0.2'])
    try:
        assert [t.get_text() for t in fig.legends[0].get_texts()] == ['κ = 0.1', 'κ = 0.2']
        q_main, e_main, ratio_main, u_main, alpha = (fig.axes[i] for i in (0, 2, 4, 6, 8))
        assert len(q_main.lines) == 2 + 1  # q per run, and P (the same for both) once
        assert len(u_main.lines) == 2
        assert len(alpha.lines) == 3 * 2
        assert 'deg' in q_main.get_ylabel() and 'N·m' in u_main.get_ylabel()
        assert all(ax.get_xlabel() == 't [s]' for ax in fig.axes)
        q_colours = {line.get_color() for line in q_main.lines[:2]}
        assert q_main.lines[2].get_color() not in q_colours  # P apart from every run
        e_colours = {e_main.lines[0].get_color(), e_main.lines[3].get_color()}
        assert e_main.lines[1].get_color() not in e_colours  # ±ϑ apart from every e
        # e/ϑ: one curve per run, inside the bound lines at ±1
        assert sorted(line.get_ydata()[0] for line in ratio_main.lines[1:3]) == [-1.0, 1.0]
    finally:
        plt.close(fig)


def test_cli_writes_json_table_and_png(nominal_bag, stiff_bag, nominal_run, tmp_path, capsys):
    out, png = tmp_path / 'metrics.json', tmp_path / 'compare.png'
    params = write_params(tmp_path / 'sec52.yaml', kappa=0.1, use_sim_time=True)
    rc = main(
        [
            str(nominal_bag),
            str(stiff_bag),
            '--labels',
            'nominal',
            'stiff',
            '--json',
            str(out),
            '--plot',
            str(png),
            '--regression',
            '--params-file',
            str(params),
        ]
    )
    assert rc == 0
    table = capsys.readouterr().out
    assert 'main_boom_joint' in table and 'identical' in table and 'DIFFERS' in table

    doc = json.loads(out.read_text())
    assert doc['params_file'] == str(params)
    nominal, stiff = doc['bags']
    assert set(nominal) == {
        'label',
        'path',
        'duration_s',
        'error_source',
        'bound_source',
        'joints',
        'alpha_range',
        'counts',
        'missing',
        'duplicates',
        'skipped_topics',
        'regression',
        'assumption_w',
        'measured_error_source',
        'measured_joints',
    }
    assert nominal['assumption_w'] is None  # these bags carry no /ac/plant_truth
    assert nominal['measured_joints'] is None  # so the error judged is the measured one
    assert set(nominal['joints'][0]) == {
        'joint',
        'max_bound_ratio',
        'first_bound_crossing_s',
        'max_abs_error_rad',
        'max_abs_error_deg',
        'rms_error_rad',
        'rms_error_deg',
        'final_error_rad',
        'final_error_deg',
        'max_abs_u_Nm',
        'chattering_Nm_per_s',
    }
    assert (nominal['label'], stiff['label']) == ('nominal', 'stiff')
    assert_metrics(nominal['joints'], expected_joint_metrics(nominal_run, slice(0, STEPS)))
    assert nominal['regression'] == {
        'max_abs_diff_Nm': [0.0, 0.0],
        'steps_compared': STEPS,
        'steps_fed': STEPS + 1,
        'identical': True,
    }
    assert stiff['regression']['identical'] is False  # recorded with κ = 0.2, ξ = 8

    assert png.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    height, width, _ = matplotlib.image.imread(png).shape
    assert width > 1000 and height > 1000


def test_cli_errors(nominal_bag, tmp_path, capsys):
    assert main([str(tmp_path / 'absent')]) == 1
    assert 'no such bag' in capsys.readouterr().err
    bad = write_params(tmp_path / 'bad.yaml', kappa=-1.0)
    assert main([str(nominal_bag), '--regression', '--params-file', str(bad)]) == 1
    assert "'kappa'" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exc:
        main([str(nominal_bag), '--labels', 'a', 'b'])
    assert exc.value.code == 2


def test_cli_reads_the_rosbag2_sample_as_not_a_run(capsys):
    assert main([str(SAMPLES / 'only_topics.mcap')]) == 1
    assert '/ac/controller_state' in capsys.readouterr().err
