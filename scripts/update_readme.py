"""Regenerate the README's generated sections from the specs and the committed figures.

    .venv/bin/python scripts/update_readme.py
    .venv/bin/python scripts/update_readme.py --paper-metrics bags/paper/metrics.json

Each section stands between `<!-- NAME:begin -->` and `<!-- NAME:end -->`: `parameters`
from the nodes' specs, `results` from docs/results/paper_metrics.json (the summary of an
`ac_experiment run paper` metrics.json, written by --paper-metrics), `baselines` (the
crossing times of LQR and ACBC) from it too, `robustness` from
docs/results/robustness/metrics.json (`ac_experiment run robustness`), `speed` from
docs/results/benchmark.json (`benchmarks/benchmark.py --json`) and `slowest_tests` from
docs/results/test_durations.json (`scripts/test.sh`, through `--durations-json`).
test/test_readme.py
fails when a section is out of date.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
import textwrap
from pathlib import Path
from typing import Any, Dict, List, Optional, Tuple

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from ac_common.parameter_spec import spec_table  # noqa: E402
from ac_controller.parameters import CONTROLLER_SPECS  # noqa: E402
from ac_sim.parameters import SIM_SPECS  # noqa: E402
from ac_trajectory.parameters import TRAJECTORY_SPECS  # noqa: E402

README = ROOT / 'README.md'
RESULTS = ROOT / 'docs' / 'results'
PAPER_METRICS = RESULTS / 'paper_metrics.json'
BENCHMARK = RESULTS / 'benchmark.json'
ROBUSTNESS = RESULTS / 'robustness' / 'metrics.json'
TEST_DURATIONS = RESULTS / 'test_durations.json'
SLOWEST_TESTS = 15
PLANTS = {'paper_sec52': 'Sec. 5.2 uncertain', 'nominal': 'nominal'}
JOINT_FIELDS = (
    'joint',
    'max_bound_ratio',
    'first_bound_crossing_s',
    'rms_error_deg',
    'max_abs_u_Nm',
    'chattering_Nm_per_s',
)


# -- parameters -------------------------------------------------------------------------------


def parameter_tables() -> str:
    parts = []
    for node, specs in (
        ('ac_sim', SIM_SPECS),
        ('ac_trajectory', TRAJECTORY_SPECS),
        ('ac_controller', CONTROLLER_SPECS),
    ):
        parts.append(f'### {node}\n\n{spec_table(specs)}\n')
    return '\n'.join(parts)


# -- results: the paper experiment ------------------------------------------------------------


def run_summary(run, entry: Optional[Dict[str, Any]], failure: Optional[str]) -> Dict[str, Any]:
    """What the README's run table needs of one run's metrics entry."""
    head = {
        'run_id': run.run_id,
        'label': run.label,
        'controller': run.parameters.get('ac_controller', {}).get('controller_type', 'adcbc'),
        'plant': run.parameters.get('ac_sim', {}).get('uncertainty_profile', 'paper_sec52'),
    }
    if entry is None:
        return {**head, 'failed': failure or 'no metrics'}
    alpha = entry.get('alpha_range') or {}
    w = entry.get('assumption_w')
    regression = entry.get('regression')
    return {
        **head,
        'duration_s': entry['duration_s'],
        'wall_time_s': entry.get('wall_time_s'),
        'joints': [{k: j[k] for k in JOINT_FIELDS} for j in entry['joints']],
        'alpha_max': max((a['max'] for a in alpha.values()), default=None),
        'w_range': None if w is None else [w['min'], w['max']],
        'regression_identical': None if regression is None else regression['identical'],
    }


def paper_summary(metrics: Dict[str, Any]) -> Dict[str, Any]:
    """The summary of an experiment's metrics.json that the README's tables are made from."""
    from ac_experiment.experiments import load_experiment

    experiment = load_experiment(metrics['experiment'])
    if len(experiment.runs) != len(metrics['runs']):
        raise SystemExit(
            f"metrics.json has {len(metrics['runs'])} runs, experiment "
            f"{experiment.name} has {len(experiment.runs)}"
        )
    failures = metrics.get('failures') or {}
    return {
        'generated_by': 'scripts/update_readme.py --paper-metrics, from ac_experiment run '
        f"{metrics['experiment']}'s metrics.json",
        'experiment': metrics['experiment'],
        'claims': [
            {
                'section': section,
                'paper': c['paper'],
                'passed': c['passed'],
                'measured': c['measured'],
            }
            for section, claims in metrics['claims'].items()
            for c in claims
        ],
        'runs': [
            run_summary(run, entry, failures.get(run.run_id))
            for run, entry in zip(experiment.runs, metrics['runs'])
        ],
    }


def _cell(text: str) -> str:
    return text.replace('|', '\\|')


def _row(*cells: object) -> str:
    return '| ' + ' | '.join(str(c) for c in cells) + ' |'


def _num(value: Optional[float], spec: str, bold_from: Optional[float] = None) -> str:
    if value is None:
        return '–'
    text = format(value, spec)
    return f'**{text}**' if bold_from is not None and value >= bold_from else text


def _sci(value: float, digits: int) -> str:
    """1.85e5 rather than 1.85e+05: a table cell, not a float literal."""
    mantissa, exponent = f'{value:.{digits}e}'.split('e')
    return f'{mantissa}e{int(exponent)}'


def claims_table(summary: Dict[str, Any]) -> List[str]:
    rows = [_row("paper's claim", 'result', 'measured'), _row('---', '---', '---')]
    for c in summary['claims']:
        result = 'PASS' if c['passed'] else '**FAIL**'
        rows.append(_row(_cell(c['paper']), result, _cell(c['measured'])))
    return rows


RUN_COLUMNS = (
    'run (60 s)',
    'controller',
    'plant',
    'max \\|e\\|/ϑ main',
    'max \\|e\\|/ϑ aux',
    'left the bound at [s]',
    'rms e aux [°]',
    'max \\|u1\\| [N·m]',
    'TV(u) [N·m/s]',
    'law replayed',
)


def run_row(run: Dict[str, Any]) -> str:
    name = f"{run['label']} (`{run['run_id']}`)"
    plant = PLANTS.get(run['plant'], run['plant'])
    if 'failed' in run:
        blanks = [''] * (len(RUN_COLUMNS) - 4)
        return _row(name, run['controller'], plant, f"run failed: {_cell(run['failed'])}", *blanks)
    main, aux = run['joints']
    crossings = [
        j['first_bound_crossing_s']
        for j in run['joints']
        if j['first_bound_crossing_s'] is not None
    ]
    tv = sum(j['chattering_Nm_per_s'] or 0.0 for j in run['joints'])
    replayed = {True: 'identical', False: '**differs**', None: '–'}[run['regression_identical']]
    first_left = min(crossings) if crossings else None
    return _row(
        name,
        run['controller'],
        plant,
        _num(main['max_bound_ratio'], '.3f', 1.0),
        _num(aux['max_bound_ratio'], '.3f', 1.0),
        _num(first_left, '.2f'),
        _num(aux['rms_error_deg'], '.3f'),
        _sci(main['max_abs_u_Nm'], 2),
        _sci(tv, 1),
        replayed,
    )


def results_section(summary: Dict[str, Any]) -> str:
    runs = summary['runs']
    walls = [r['wall_time_s'] for r in runs if r.get('wall_time_s') is not None]
    passed = sum(c['passed'] for c in summary['claims'])
    each = f', each {min(walls) / 60:.1f}–{max(walls) / 60:.1f} min of wall time' if walls else ''
    lines = [
        f"{passed} of {len(summary['claims'])} claims PASS in this run of `ac_experiment run "
        f"{summary['experiment']}` on this machine ({len(runs)} runs{each}). The tables are "
        'generated from `docs/results/paper_metrics.json`.',
        '',
    ]
    lines += claims_table(summary) + ['']
    lines += [_row(*RUN_COLUMNS), _row(*['---'] * len(RUN_COLUMNS))]
    lines += [run_row(r) for r in runs]
    return '\n'.join(lines) + '\n'


# -- speed: the benchmark ---------------------------------------------------------------------


def _limits(low: Optional[float], high: Optional[float], unit: str) -> str:
    if low is not None and high is not None:
        if low == high:
            return f'{low:g}{unit}'
        return f'within ±{high:g}{unit}' if low == -high else f'{low:g}–{high:g}{unit}'
    return f'≤ {high:g}{unit}' if high is not None else f'≥ {low:g}{unit}'


def _target(bench: Dict[str, Any], key: str, unit: str = '') -> str:
    """The target as the benchmark wrote it, and whether this run met it."""
    target = bench['targets'].get(key)
    if target is None:
        return '—'
    verdict = 'met' if target['met'] else '**missed**'
    return f"{_limits(target['min'], target['max'], unit)} ({verdict})"


# Each: the README rows of one benchmark figure, or None when the run did not measure it.


def _law(b: Dict[str, Any]) -> Optional[str]:
    f = b['figures']
    if 'law_us' not in f:
        return None
    return _row(
        'ADCBC law, one call',
        f"{f['law_us']:.1f} µs ({f['law_with_safety_us']:.1f} µs with the safety layer, "
        'as the node runs it)',
        _target(b, 'law_with_safety_us', ' µs'),
    )


def _offline(b: Dict[str, Any]) -> Optional[str]:
    f = b['figures']
    if 'offline_s' not in f:
        return None
    return _row(
        'offline 60 s Sec. 5.2 scenario', f"{f['offline_s']:.2f} s", _target(b, 'offline_s', ' s')
    )


def _graph(b: Dict[str, Any]) -> Optional[str]:
    f = b['figures']
    if 'graph_one_process_us_per_step' not in f:
        return None
    return '\n'.join(
        [
            _row(
                'node graph, three nodes in one process',
                f"{f['graph_one_process_us_per_step']:.0f} µs per step "
                f"(60 s in {f['graph_one_process_60s_s']:.0f} s)",
                _target(b, 'graph_one_process_us_per_step', ' µs'),
            ),
            _row(
                'node graph, three processes',
                f"{f['graph_three_processes_us_per_step']:.0f} µs per step "
                f"(60 s in {f['graph_three_processes_60s_s']:.0f} s)",
                f"60 s in {_target(b, 'graph_three_processes_60s_s', ' s')}",
            ),
            _row(
                'bare rclpy ping-pong (JointState there and back, same QoS and executor)',
                f"{f['ping_pong_us']:.0f} µs per round trip",
                '—',
            ),
            _row(
                'graph step / ping-pong',
                f"{f['graph_over_ping_pong']:.1f}×",
                _target(b, 'graph_over_ping_pong', '×'),
            ),
        ]
    )


def _composed(b: Dict[str, Any]) -> Optional[str]:
    f = b['figures']
    if 'graph_composed_us_per_step' not in f:
        return None
    return _row(
        'node graph composed in one process (`ac_stack`)',
        f"{f['graph_composed_us_per_step']:.0f} µs per step "
        f"(60 s in {f['graph_composed_60s_s']:.0f} s)",
        _target(b, 'graph_composed_us_per_step', ' µs'),
    )


def _realtime_1khz(b: Dict[str, Any]) -> Optional[str]:
    f = b['figures']
    rows = []
    for prefix, label in (('', 'default scheduling'), ('fifo_', 'SCHED_FIFO')):
        for load, when in (('', 'unloaded'), ('hog_', 'under a CPU hog')):
            key = f'realtime_1khz_{prefix}{load}'
            if f'{key}jitter_p99_us' not in f:
                continue
            jitter, latency = f'{key}jitter_p99_us', f'{key}latency_p99_us'
            rows.append(
                _row(
                    f'realtime plant at 1 kHz, {label}, {when}',
                    f"jitter p99 {f[jitter]:.0f} µs, command latency p99 {f[latency]:.0f} µs "
                    f"(mean {f[key + 'latency_mean_us']:.0f} µs)",
                    f"{_target(b, jitter, ' µs')}; {_target(b, latency, ' µs')}"
                    if not load
                    else '—',
                )
            )
    return '\n'.join(rows) or None


def _recorder(b: Dict[str, Any]) -> Optional[str]:
    f = b['figures']
    if 'recorder_msg_per_s' not in f:
        return None
    return _row(
        '`ac_record` fed the lockstep rate (5 topics, busy loop)',
        f"{f['recorder_msg_per_s']:.0f} msg/s reached, "
        f"{f['recorder_lost']} of {f['recorder_published']} lost",
        f"{_target(b, 'recorder_msg_per_s', ' msg/s')}; lost: {_target(b, 'recorder_lost')}",
    )


def _realtime(b: Dict[str, Any]) -> Optional[str]:
    f = b['figures']
    if 'realtime_steps_per_wall_step' not in f:
        return None
    return _row(
        'realtime plant, dt = 10 ms',
        f"{f['realtime_steps_per_wall_step']:.2f} steps per wall step "
        f"({f['realtime_scheduled_per_wall_step']:.2f} scheduled)",
        _target(b, 'realtime_steps_per_wall_step'),
    )


def _replay(b: Dict[str, Any]) -> Optional[str]:
    f = b['figures']
    if 'replay_pacing_error_percent' not in f:
        return None
    return _row(
        '`ac_replay --rate 4` pacing',
        f"{f['replay_pacing_error_percent']:+.1f} % of the recorded span / rate",
        _target(b, 'replay_pacing_error_percent', ' %'),
    )


def _batch(b: Dict[str, Any]) -> Optional[str]:
    f = b['figures']
    if 'batch_1000x60s_s' not in f:
        return None
    return '\n'.join(
        [
            _row(
                '`ac_batch`: 1000 scenarios × 60 s at 1 kHz',
                f"{f['batch_1000x60s_s']:.1f} s wall "
                f"({f['batch_ms_per_scenario_one_thread']:.1f} ms per scenario on one thread)",
                _target(b, 'batch_1000x60s_s', ' s'),
            ),
            _row(
                '`ac_batch`: 1 → 2 Dask workers',
                f"{f['batch_speedup_1_to_2_workers']:.2f}× ({f['batch_dask_1_worker_s']:.1f} s → "
                f"{f['batch_dask_2_workers_s']:.1f} s)",
                _target(b, 'batch_speedup_1_to_2_workers', '×'),
            ),
            _row(
                '`ac_batch`: Dask against the same chunks in process',
                f"{f['batch_dask_overhead_percent']:+.1f} %",
                _target(b, 'batch_dask_overhead_percent', ' %'),
            ),
        ]
    )


def _live(b: Dict[str, Any]) -> Optional[str]:
    f = b['figures']
    if 'live_view_ratio' not in f:
        return None
    return '\n'.join(
        [
            _row(
                'lockstep `ac_stack` with `ac_markers` beside it',
                f"{f['live_markers_us']:.0f} µs per step against {f['live_plain_us']:.0f} alone "
                f"(×{f['live_markers_ratio']:.2f})",
                _target(b, 'live_markers_ratio', '×'),
            ),
            _row(
                '… and the live view (`ac_foxglove` and a client)',
                f"{f['live_live_us']:.0f} µs per step (×{f['live_view_ratio']:.2f})",
                _target(b, 'live_view_ratio', '×'),
            ),
        ]
    )


def _waits(b: Dict[str, Any]) -> Optional[str]:
    """What the user waits for (benchmarks/user_waits.py), each row only where measured."""
    f = b['figures']
    if 'first_command_s' not in f:
        return None
    rows = [_row("README's first command, second run", f"{f['first_command_s']:.0f} s",
                 _target(b, 'first_command_s', ' s'))]  # fmt: skip
    if 'first_command_fresh_clone_s' in f:
        rows.append(_row("README's first command, fresh clone (set-up included)",
                         f"{f['first_command_fresh_clone_s']:.0f} s",
                         _target(b, 'first_command_fresh_clone_s', ' s')))  # fmt: skip
    for key, label in (('processes', 'three processes'), ('composed', 'composed (`ac_stack`)')):
        rows.append(_row(
            f'{label} recorded by `ac_record`, per step / ping-pong of the same run '
            f"({f['waits_ping_pong_us']:.0f} µs)",
            f"{f[f'graph_observer_{key}_us_per_step']:.0f} µs "
            f"(×{f[f'graph_observer_{key}_over_ping_pong']:.2f})",
            _target(b, f'graph_observer_{key}_over_ping_pong', '×'),
        ))  # fmt: skip
    rows.append(_row('`ac_certify`, 200 scenarios with 3 re-runs through the graph',
                     f"{f['certify_200_rerun_3_s']:.0f} s",
                     _target(b, 'certify_200_rerun_3_s', ' s')))  # fmt: skip
    rows.append(_row('the two once-failing tests beside two CPU hogs',
                     f"{'passed' if f['hog_tests_passed'] else 'failed'} "
                     f"({f['hog_tests_s']:.0f} s)", 'pass'))  # fmt: skip
    return '\n'.join(rows)


SPEED_ROWS = (_law, _offline, _graph, _composed, _recorder, _realtime, _realtime_1khz, _replay)
SPEED_ROWS += (_batch, _live, _waits)


def speed_section(bench: Dict[str, Any]) -> str:
    start = bench['machine_at_start']
    load = start['load_average_1_5_15_min'][0]
    busy = ' (other work shared the machine)' if load > 0.5 * start['cpus'] else ''
    lines = [
        f"Measured by `benchmarks/benchmark.py --json` on {bench['date'][:10]}, "
        f"{start['cpus']} cores, load average {load:.1f} at the start{busy}. Generated from "
        '`docs/results/benchmark.json`.',
        '',
        _row('figure', 'measured', 'target'),
        _row('---', '---', '---'),
    ]
    lines += [row for row in (r(bench) for r in SPEED_ROWS) if row]
    return '\n'.join(lines) + '\n'


# -- prose: the baselines and the robustness sweep -------------------------------------------

JOINT_WORDS = {'main_boom_joint': 'main boom', 'aux_boom_joint': 'auxiliary boom'}


def _run(summary: Dict[str, Any], run_id: str) -> Dict[str, Any]:
    return next(r for r in summary['runs'] if r['run_id'] == run_id)


def _crossings(run: Dict[str, Any]) -> str:
    """'at 30.58 s (auxiliary boom, max |e|/ϑ 4.663) and 37.32 s (main boom, 1.994)'."""
    left = sorted(
        (j for j in run['joints'] if j['first_bound_crossing_s'] is not None),
        key=lambda j: j['first_bound_crossing_s'],
    )
    if not left:
        return 'never'
    parts = [
        f"{j['first_bound_crossing_s']:.2f} s ({JOINT_WORDS.get(j['joint'], j['joint'])}, "
        f"{'max |e|/ϑ ' if i == 0 else ''}{j['max_bound_ratio']:.3f})"
        for i, j in enumerate(left)
    ]
    return 'at ' + ' and '.join(parts)


def _worst(run: Dict[str, Any]) -> float:
    return max(j['max_bound_ratio'] for j in run['joints'])


def baselines_section(summary: Dict[str, Any]) -> str:
    """The first bullet under the results: PD + gravity, and what the bound rules out."""
    pd = _run(summary, 'fig5_6/pd_gravity')
    lqr, acbc = _run(summary, 'fig5_6/lqr'), _run(summary, 'fig7_8/acbc')
    keeps = 'keeps this bound as well' if _worst(pd) < 1.0 else 'does not keep this bound'
    text = (
        f'- **The everyday baseline.** PD with nominal gravity compensation {keeps} (max '
        f'|e|/ϑ {_worst(pd):.3f}, its row above). What the bound rules out on this task is '
        f'LQR, which leaves it {_crossings(lqr)}, and the untransformed ACBC, '
        f'{_crossings(acbc)} under the Sec.\u00a05.2 uncertainty.'
    )
    return _wrapped(text, indent='  ')


# effect: (what ADCBC held, in words; how it broke), each formatted with level labels.
EFFECT_WORDS = {
    'delay': ('delay up to {}', '{} delay'),
    'lag': ('lag up to {}', '{} lag'),
    'noise': ('{} sensor noise', '{} sensor noise'),
    'friction': ('Coulomb friction of {} of the gravity torque', '{} friction'),
    'payload': ('a payload of {} of m', 'a payload of {} of m landing at 30 s'),
}
CONTROLLER_WORDS = {'adcbc': 'ADCBC', 'acbc': 'ACBC', 'pd_gravity': 'PD + gravity'}


def _and(items: List[str]) -> str:
    return items[0] if len(items) == 1 else ', '.join(items[:-1]) + ' and ' + items[-1]


def _sweeps(metrics: Dict[str, Any]) -> Dict[Tuple[str, str], Dict[str, Any]]:
    """{(controller, effect): its bound_sweep claim}."""
    claims = [c for cs in metrics['claims'].values() for c in cs if c['check'] == 'bound_sweep']
    return {(c['controller'], c['effect']): c for c in claims}


def _held_words(effect: str, claim: Dict[str, Any]) -> Optional[str]:
    held = [lv['label'] for lv in claim['levels'] if lv['held'] and lv['label'] != 'ideal']
    if not held:
        return None
    labels = held[-1:] if claim['first_broken'] is None and effect in ('delay', 'lag') else held
    return EFFECT_WORDS[effect][0].format(_and(labels))


def _broken_level(claim: Dict[str, Any]) -> Dict[str, Any]:
    return next(lv for lv in claim['levels'] if lv['label'] == claim['first_broken'])


def _same_maximum(effect: str, ours: Dict[str, Any], pd: Dict[str, Any]) -> Optional[str]:
    """Where ADCBC's fall-back made its maximum PD + gravity's (to the 3 digits shown)."""
    broken = [lv for lv in ours['levels'] if not lv['held']]
    pd_levels = {lv['label']: lv for lv in pd['levels']}
    same = [
        lv['label']
        for lv in broken
        if lv['label'] in pd_levels
        and (lv.get('fallback') or {}).get('share', 0.0) > 0.0
        and f"{max(lv['ratio']):.3f}" == f"{max(pd_levels[lv['label']]['ratio']):.3f}"
    ]
    if not same:
        return None
    if len(same) == len(broken):
        return f'under every {effect}'
    return f'at {_and(same)} {effect}'


def robustness_section(metrics: Dict[str, Any]) -> str:
    """The robustness paragraph, every number from the sweep's metrics.json."""
    sweeps = _sweeps(metrics)
    effects = [e for e in EFFECT_WORDS if ('adcbc', e) in sweeps]
    held = [w for e in effects if (w := _held_words(e, sweeps['adcbc', e]))]
    broken = [e for e in effects if sweeps['adcbc', e]['first_broken'] is not None]
    text = (
        f"`ac_experiment run robustness` ({len(metrics['runs'])} runs) puts "
        f"{_and(list(CONTROLLER_WORDS.values()))} on the Sec.\u00a05.2 plant under "
        'friction, a payload, delay, sensor noise and actuator lag, and judges the bound on '
        f'the true error. ADCBC keeps it under {_and(held)}.'
    )
    if broken:
        breaks = []
        for e in broken:
            level = _broken_level(sweeps['adcbc', e])
            j = int(max(range(2), key=lambda i: level['ratio'][i])) + 1
            words = EFFECT_WORDS[e][1].format(level['label'])
            breaks.append(f"{words} (max |e{j}|/ϑ{j} {max(level['ratio']):.3f})")
        pd_same = all(
            sweeps.get(('pd_gravity', e), {}).get('first_broken')
            == sweeps['adcbc', e]['first_broken']
            for e in broken
        )
        text += f" It breaks at {_and(breaks)}{', as PD + gravity does' if pd_same else ''}"
        same = [
            w
            for e in broken
            if ('pd_gravity', e) in sweeps
            and (w := _same_maximum(e, sweeps['adcbc', e], sweeps['pd_gravity', e]))
        ]
        if same:
            text += (
                '; past the break its safety layer runs PD + gravity, so '
                f'{_and(same)} both show the same maximum'
            )
        text += '.'
    acbc = [sweeps['acbc', e]['first_broken'] for e in effects if ('acbc', e) in sweeps]
    if acbc and all(b == 'ideal' for b in acbc):
        text += ' ACBC breaks everywhere, the ideal plant included.'
    else:
        where = [f'{b} {e}' for e, b in zip(effects, acbc) if b is not None]
        text += f" ACBC breaks at {_and(where)}." if where else ' ACBC keeps it everywhere.'
    text += (
        ' Generated from `docs/results/robustness/metrics.json`; report: '
        '[docs/results/robustness/report.md](docs/results/robustness/report.md).'
    )
    return _wrapped(text)


def _wrapped(text: str, indent: str = '') -> str:
    lines = textwrap.wrap(text, width=91, subsequent_indent=indent, break_on_hyphens=False,
                          break_long_words=False)  # fmt: skip
    return '\n'.join(lines) + '\n'


# -- the slowest tests ------------------------------------------------------------------------


def slowest_tests_section(durations: Dict[str, Any]) -> str:
    """The SLOWEST_TESTS slowest tests of the run that wrote `durations` (`--durations-json`)."""
    load = durations['load_average_1_5_15_min'][0]
    workers = durations.get('workers', 1)
    wall = f"{durations['wall_s'] / 60:.1f} min of wall time, " if 'wall_s' in durations else ''
    lines = [
        f"The {SLOWEST_TESTS} slowest of {durations['tests']} tests in the run of "
        f"{durations['date'][:10]} ({durations['cpus']} cores, {workers} test "
        f"worker{'s' if workers != 1 else ''}, load average {load:.1f} at its "
        f"end; {wall}{durations['total_s'] / 60:.1f} min of tests in all), setup and teardown "
        'included: a module\'s shared run counts for its first test. Generated from '
        '`docs/results/test_durations.json`, which `scripts/test.sh` writes on a whole run.',
        '',
        _row('test', 'seconds'),
        _row('---', '---:'),
    ]
    lines += [
        _row(f"`{t['test']}`", f"{t['seconds']:.1f}") for t in durations['slowest'][:SLOWEST_TESTS]
    ]
    return '\n'.join(lines) + '\n'


# -- the README -------------------------------------------------------------------------------


def _load(path: Path) -> Dict[str, Any]:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise SystemExit(f'{path}: {exc}') from None


def sections() -> Dict[str, str]:
    return {
        'parameters': parameter_tables(),
        'results': results_section(_load(PAPER_METRICS)),
        'speed': speed_section(_load(BENCHMARK)),
        'baselines': baselines_section(_load(PAPER_METRICS)),
        'robustness': robustness_section(_load(ROBUSTNESS)),
        'slowest_tests': slowest_tests_section(_load(TEST_DURATIONS)),
    }


def replace_section(text: str, name: str, body: str) -> str:
    begin, end = f'<!-- {name}:begin -->', f'<!-- {name}:end -->'
    pattern = re.compile(re.escape(begin) + '.*?' + re.escape(end), re.S)
    if not pattern.search(text):
        raise SystemExit(f'README.md has no {begin} … {end} section')
    return pattern.sub(lambda _: f'{begin}\n{body}{end}', text)


def updated(text: str) -> str:
    for name, body in sections().items():
        text = replace_section(text, name, body)
    return text


def main(argv: Optional[List[str]] = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        '--paper-metrics',
        type=Path,
        metavar='METRICS_JSON',
        help=f'first write {PAPER_METRICS.relative_to(ROOT)} from this experiment metrics.json',
    )
    args = parser.parse_args(argv)
    if args.paper_metrics is not None:
        summary = paper_summary(_load(args.paper_metrics))
        PAPER_METRICS.parent.mkdir(parents=True, exist_ok=True)
        PAPER_METRICS.write_text(json.dumps(summary, indent=2, ensure_ascii=False) + '\n')
    README.write_text(updated(README.read_text()))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
