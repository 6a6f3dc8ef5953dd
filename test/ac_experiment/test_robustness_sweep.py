"""The robustness sweep: its definition, and a report that names where each bound first broke."""

import copy
import math

import numpy as np
import pytest
import yaml

from ac_common.crane_model import NOMINAL_PARAMETERS, gravity_vector
from ac_common.parameter_spec import resolve
from ac_experiment.claims import bound_held, first_broken, sweep_results
from ac_experiment.experiments import (
    NODE_SPECS,
    ExperimentError,
    check_run_parameters,
    load_experiment,
    node_values,
)
from ac_experiment.report import write_report
from ac_experiment.robustness_report import Trace, agreement, fallback_stats

CONTROLLERS = ('adcbc', 'acbc', 'pd_gravity')


@pytest.fixture(scope='module')
def robustness():
    return load_experiment('robustness')


def _values(run, node):
    return resolve(NODE_SPECS[node], node_values(run.parameters.get(node, {})))


def test_every_run_of_the_sweep_exists_and_validates_against_the_node_specs(robustness):
    (section,) = robustness.sections
    sweep = section.sweep
    assert [c for c, _ in sweep.controllers] == list(CONTROLLERS)
    assert (sweep.guaranteed, sweep.fallback) == ('adcbc', 'pd_gravity')
    assert [e.name for e in sweep.effects] == ['friction', 'payload', 'delay', 'noise', 'lag']
    names = {r.run_id.split('/', 1)[1]: r for r in robustness.runs}
    swept = {
        sweep.run_name(c, level) for c in CONTROLLERS for e in sweep.effects
        for level, _ in sweep.effect_levels(e)
    }  # fmt: skip
    assert swept == set(names) and len(names) == 45
    for name, run in names.items():
        check_run_parameters(run.parameters)  # raises on anything a node would refuse
        for node in NODE_SPECS:
            _values(run, node)
        assert _values(run, 'ac_controller')['controller_type'] == name.split('/')[0]
    # A figure per effect and the fall-back's (each PNG gets its SVG beside it).
    files = [f['file'] for f in section.figures]
    assert files == [f'{e}.png' for e in ('friction', 'payload', 'delay', 'noise', 'lag')] + [
        'fallback.png'
    ]


@pytest.mark.parametrize('controller', CONTROLLERS)
def test_the_levels_are_the_issues_in_physical_units(robustness, controller):
    runs = {r.run_id.split('/', 1)[1]: r for r in robustness.runs}
    sim = {name.split('/')[1]: _values(r, 'ac_sim') for name, r in runs.items()
           if name.startswith(controller + '/')}  # fmt: skip
    q0 = [math.radians(v) for v in sim['ideal']['initial_position_deg']]
    gravity = gravity_vector(NOMINAL_PARAMETERS, *q0)
    for level, share in (
        ('friction_1pct', 0.01),
        ('friction_5pct', 0.05),
        ('friction_10pct', 0.1),
    ):
        for i in range(2):  # Coulomb level as a share of the gravity torque at the start
            assert sim[level]['coulomb_friction'][i] / gravity[i] == pytest.approx(share, rel=0.1)
    m = NOMINAL_PARAMETERS.container_mass
    for level, share in (('payload_50pct', 0.5), ('payload_100pct', 1.0), ('payload_200pct', 2.0)):
        assert sim[level]['payload_mass'] == pytest.approx(share * m)
        assert 0.0 < sim[level]['payload_time'] < sim[level]['duration']  # lands mid-move
    for level, ms in (('delay_1ms', 1), ('delay_5ms', 5), ('delay_20ms', 20)):
        steps, dt = sim[level]['measurement_delay_steps'], sim[level]['dt']
        assert steps * dt == pytest.approx(ms * 1e-3)
    for level, ms in (('lag_10ms', 10), ('lag_50ms', 50), ('lag_100ms', 100)):
        assert list(sim[level]['actuator_time_constant']) == pytest.approx([ms * 1e-3] * 2)
    # 16 bits over a turn: r = 2π / 2¹⁶.
    assert sim['noise_encoder16']['encoder_resolution'][0] == pytest.approx(
        2 * math.pi / 2**16, rel=0.01
    )
    ideal = sim['ideal']  # every effect off
    assert list(ideal['coulomb_friction']) == list(ideal['actuator_time_constant']) == [0.0, 0.0]
    assert ideal['payload_mass'] == 0.0 and ideal['measurement_delay_steps'] == 0


SWEEP_DOC = {
    'params_file': '{params}',
    'sweep': {
        'controllers': {'g': 'Guarded', 'f': 'Fallback'},
        'guaranteed': 'g',
        'fallback': 'f',
        'baseline': {'base': 'ideal'},
        'effects': [
            {'name': 'push', 'title': 'Push, in kN', 'levels': {'p1': '1', 'p2': '2', 'p3': '3'}},
            {'name': 'shake', 'title': 'Shake', 'levels': {'s1': 'low', 's2': 'high'}},
        ],
    },
}


def sweep_file(tmp_path):
    """An experiment file of the sweep above, every run a plain copy of sec52.yaml's."""
    from ac_experiment.experiments import experiments_dir

    doc = copy.deepcopy(SWEEP_DOC)
    doc['params_file'] = str(experiments_dir().parent / 'sec52.yaml')
    levels = ['base', 'p1', 'p2', 'p3', 's1', 's2']
    kind = {'g': 'adcbc', 'f': 'pd_gravity'}
    doc['runs'] = [
        {'name': f'{c}/{lv}', 'parameters': {'ac_controller': {'controller_type': kind[c]}}}
        for c in ('g', 'f')
        for lv in levels
    ]
    path = tmp_path / 'sweep.yaml'
    path.write_text(yaml.safe_dump(doc, sort_keys=False, allow_unicode=True))
    return path


def entry(main, aux, crossing=None, missing=0):
    """An analysis entry with true ratios (main, aux); the measured ones equal them."""
    joints = [
        {
            'joint': name,
            'max_bound_ratio': r,
            'first_bound_crossing_s': crossing if r >= 1.0 else None,
            'max_abs_u_Nm': 1e5,
            'chattering_Nm_per_s': 10.0,
            'rms_error_deg': 0.1,
        }
        for name, r in (('main_boom_joint', main), ('aux_boom_joint', aux))
    ]
    return {
        'joints': joints,
        'measured_joints': [dict(j) for j in joints],
        'error_source': '/ac/plant_truth - /ac/reference',
        'missing': {'state_steps': missing},
    }


# Guarded: push holds at 1, breaks at 2 (aux), holds again at 3; shake holds throughout.
# Fallback: broken already at the baseline; its shake run failed at 'high'.
SYNTHETIC = {
    'g/base': entry(0.5, 0.6),
    'g/p1': entry(0.5, 0.9),
    'g/p2': entry(0.5, 1.7, crossing=31.5),
    'g/p3': entry(0.5, 0.95),
    'g/s1': entry(0.5, 0.7),
    'g/s2': entry(0.6, 0.8),
    'f/base': entry(1.2, 0.6, crossing=4.0),
    'f/p1': entry(0.5, 0.9),
    'f/p2': entry(0.5, 1.7, crossing=30.0),
    'f/p3': entry(1.5, 2.0, crossing=12.0),
    'f/s1': entry(0.5, 0.9),
    'f/s2': None,
}


def test_the_report_names_the_first_broken_level_of_each_effect(tmp_path):
    experiment = load_experiment(str(sweep_file(tmp_path)))
    metrics = {f'sweep/{k}': v for k, v in SYNTHETIC.items() if v is not None}
    summary = write_report(experiment, metrics, {}, tmp_path, {'sweep/f/s2': 'exit 1'})
    results = {(r['effect'], r['controller']): r for r in summary['sweep']}
    assert results['push', 'g']['first_broken'] == '2'
    assert results['shake', 'g']['first_broken'] is None and results['shake', 'g']['passed']
    assert results['push', 'f']['first_broken'] == 'ideal'  # the baseline itself
    assert results['shake', 'f']['first_broken'] == 'ideal'
    assert not results['push', 'g']['passed']
    assert [e['held'] for e in results['shake', 'f']['levels']] == [False, True, None]
    report = (tmp_path / 'report.md').read_text()
    assert (
        '- **Push:** held at ideal, 1; breaks at 2 (max \\|e\\|/ϑ main 0.500, aux 1.700, '
        'left at 31.50 s); held again at 3.' in report
    )
    assert '- **Shake:** held at every level, up to high (max \\|e\\|/ϑ 0.800).' in report
    assert '| Push | **breaks at 2** | broken already at ideal |' in report
    assert '**The bound held at every level in 1 of 4 (effect, controller) sweeps' in report
    assert 'run failed' in report  # the fallback's shake run, high
    for name in ('push', 'shake'):
        assert (tmp_path / f'{name}.png').read_bytes()[:4] == b'\x89PNG'
        assert b'<svg' in (tmp_path / f'{name}.svg').read_bytes()[:400]
        assert f'({name}.png)' in report


def test_a_verdict_needs_a_complete_run_inside_the_bound_but_not_to_break_it():
    assert bound_held(entry(0.5, 0.99)) is True
    assert bound_held(entry(0.5, 1.0)) is False  # reaching ϑ is leaving the DDCP (Eq. 9)
    assert bound_held(entry(0.5, 0.5, missing=3)) is None  # cut short: proves nothing
    assert bound_held(entry(0.5, 1.3, missing=3)) is False  # but it did break
    assert bound_held(None) is None
    levels = [{'held': True}, {'held': None}, {'held': False, 'label': 'x'}, {'held': False}]
    assert first_broken(levels)['label'] == 'x'


def test_a_sweep_naming_a_run_the_file_lacks_is_refused(tmp_path):
    path = sweep_file(tmp_path)
    doc = yaml.safe_load(path.read_text())
    doc['runs'] = [r for r in doc['runs'] if r['name'] != 'f/p2']
    path.write_text(yaml.safe_dump(doc, sort_keys=False, allow_unicode=True))
    with pytest.raises(
        ExperimentError, match=r"sweep names runs the file does not have: \['f/p2'\]"
    ):
        load_experiment(str(path))


def test_sweep_results_follow_the_sweeps_order(tmp_path):
    sweep = load_experiment(str(sweep_file(tmp_path))).sections[0].sweep
    results = sweep_results(sweep, SYNTHETIC)
    assert [(r['effect'], r['controller']) for r in results] == [
        ('push', 'g'), ('push', 'f'), ('shake', 'g'), ('shake', 'f'),
    ]  # fmt: skip
    assert [e['label'] for e in results[0]['levels']] == ['ideal', '1', '2', '3']


def trace(q, ratio, fallback):
    t = np.arange(len(fallback)) * 0.5
    return Trace(t, np.asarray(q, float), np.asarray(ratio, float), np.asarray(fallback, bool))


def test_fallback_stats_count_the_samples_and_entries():
    on = [0, 0, 0, 1, 1, 0, 0, 1, 1, 1]  # two entries: at 1.5 s and 3.5 s; on at the end
    stats = fallback_stats(trace(np.zeros((10, 2)), np.zeros((10, 2)), on))
    assert stats == {
        'share': 0.5, 'first_s': 1.5, 'last_entry_s': 3.5, 'entries': 2, 'at_end': True,
    }  # fmt: skip


def test_agreement_finds_the_stretch_where_two_runs_are_one():
    n = 10
    q_b = np.zeros((n, 2))
    q_a = q_b.copy()
    q_a[:4, 1] = 0.01  # apart until index 4, then the same run
    ratio = np.tile(np.linspace(0.2, 2.0, n)[:, None], (1, 2))
    ratio[-1] = 1.0  # the peak at index 8 (4.0 s), not at the end
    on = [0] * 3 + [1] * 7
    cmp = agreement(trace(q_a, ratio, on), trace(q_b, ratio, [0] * n))
    assert cmp['peak_s'] == cmp['other_peak_s'] == 4.0
    assert cmp['fallback_at_peak'] and cmp['state_difference_at_peak_rad'] == 0.0
    assert (cmp['same_from_s'], cmp['same_to_s']) == (2.0, 4.5)
    assert (cmp['fallback_from_s'], cmp['fallback_to_s']) == (1.5, 4.5)  # on from index 3
    q_a[8, 0] = 1e-3  # apart at the peak: no stretch
    apart = agreement(trace(q_a, ratio, on), trace(q_b, ratio, [0] * n))
    assert apart['same_from_s'] is None and apart['state_difference_at_peak_rad'] == 1e-3


def test_the_committed_report_is_of_the_sweep_as_configured(robustness):
    """docs/results/robustness holds one run of every run, in order, and every figure it shows."""
    import json
    import re
    from pathlib import Path

    results = Path(__file__).resolve().parents[2] / 'docs' / 'results' / 'robustness'
    doc = json.loads((results / 'metrics.json').read_text())
    assert [r['run_id'] for r in doc['runs']] == [r.run_id for r in robustness.runs], (
        're-run ac_experiment run robustness and copy its report here'
    )
    sweep = robustness.sections[0].sweep
    assert len(doc['claims']['robustness']) == len(sweep.effects) * len(sweep.controllers)
    report = (results / 'report.md').read_text()
    for name in re.findall(r'!\[[^]]*\]\(([^)]+)\)', report):
        assert (results / name).is_file() and (results / name).with_suffix('.svg').is_file()
