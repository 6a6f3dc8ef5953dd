"""The command lines of ac_run, ac_experiment, ac_certify and ac_tune, with no heavy import.

`--help` answers from here at once (`ac_experiment.programs`); the tools import numba, Dask
and rclpy only for the real work.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

STORAGE_ENV = 'AC_TUNE_STORAGE'
# `ac_batch.margins.EFFECTS` by name: that module loads the compiled model, --help must not.
MARGIN_EFFECTS = ('actuator_lag', 'coulomb_friction', 'delay', 'payload')


def add_cluster_arguments(parser: argparse.ArgumentParser) -> None:
    """Where a campaign's chunks run: a running scheduler, a LocalCluster, or in process."""
    parser.add_argument(
        '--scheduler', default=None, help='tcp://HOST:PORT of a running dask scheduler'
    )
    parser.add_argument(
        '--workers', type=int, default=None, help='LocalCluster workers (default: the cores)'
    )
    parser.add_argument(
        '--in-process', action='store_true', help='run the chunks in this process, without Dask'
    )


def build_run_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog='ac_run',
        description='`ac_run`: one scenario through the three nodes as processes, recorded '
        'and analysed.',
    )
    parser.add_argument(
        '--params-file',
        type=Path,
        default=None,
        help='ROS 2 params YAML for the three nodes (default: config/sec52.yaml)',
    )
    parser.add_argument('--name', default='sec52', help='bag name under --out (default: sec52)')
    parser.add_argument(
        '-o', '--out', type=Path, default=Path('bags'), help='where bags go (default: bags)'
    )
    parser.add_argument(
        '--duration', type=float, default=None, help='simulated seconds (default: the params file)'
    )
    parser.add_argument(
        '--overwrite',
        action='store_true',
        help=(
            'replace what an earlier ac_run wrote to <out>/<name> '
            '(its bag, metrics.json, plot.png)'
        ),
    )
    parser.add_argument(
        '--timeout', type=float, default=900.0, help='wall-time limit of the run [s]'
    )
    parser.add_argument(
        '--composed',
        action='store_true',
        help='run the three nodes in one process (ac_stack) instead of three: faster, '
        'the same numbers',
    )
    parser.add_argument(
        '--live',
        nargs='?',
        const='127.0.0.1',
        metavar='HOST',
        help='stream the run live to the Foxglove app (ac_foxglove) on ws://HOST:8765 '
        '(default HOST 127.0.0.1: this machine only)',
    )
    return parser


def build_experiment_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog='ac_experiment',
        description="`ac_experiment`: run the paper's experiments through the node graph "
        'and report.',
    )
    sub = parser.add_subparsers(dest='command', required=True)
    sub.add_parser('list', help='the experiments in config/experiments')
    run = sub.add_parser('run', help='run an experiment and write its report')
    run.add_argument(
        'name', help='experiment name (config/experiments/<name>.yaml) or a path to one'
    )
    run.add_argument(
        '-o', '--out', type=Path, default=Path('bags'), help='output directory (default: bags)'
    )
    run.add_argument(
        '--jobs', type=int, default=os.cpu_count() or 1, help='runs in parallel (default: cores)'
    )
    run.add_argument(
        '--duration',
        type=float,
        default=None,
        help='simulated seconds per run, overriding the params (for a quick look)',
    )
    run.add_argument(
        '--overwrite',
        action='store_true',
        help='replace what an earlier run wrote to <out>/<name> (bags, logs, metrics.json, '
        'report.md, figures); other files stay',
    )
    mode = run.add_mutually_exclusive_group()
    mode.add_argument(
        '--composed',
        action='store_true',
        help='run the three nodes of each run in one process (ac_stack): faster, the same '
        'numbers (default: three processes)',
    )
    mode.add_argument(
        '--processes',
        action='store_true',
        help='run the three nodes of each run as three processes (the default; for scripts '
        'that pass the mode explicitly)',
    )
    return parser


# long: the certify options, one add_argument with its help text each
def build_certify_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog='ac_certify',
        description='`ac_certify`: whether the bound holds for every plant of an uncertainty '
        'class, how surely.',
    )
    parser.add_argument('campaign', type=Path, help='campaign YAML (config/campaigns/*.yaml)')
    parser.add_argument(
        '-n',
        '--scenarios',
        type=int,
        default=None,
        help='how many scenarios (default: the campaign\'s)',
    )
    parser.add_argument('--seed', type=int, default=None, help='default: the campaign\'s')
    parser.add_argument(
        '-o',
        '--out',
        type=Path,
        default=None,
        help='output directory (default: bags/certify/<campaign name>)',
    )
    add_cluster_arguments(parser)
    parser.add_argument(
        '--chunk-size',
        type=int,
        default=None,
        help='scenarios per task (default: about 8 tasks per worker, ≤ 64)',
    )
    parser.add_argument(
        '--rerun-worst',
        type=int,
        default=3,
        metavar='K',
        help='re-run the K worst scenarios through the node graph (default 3)',
    )
    mode = parser.add_mutually_exclusive_group()
    mode.add_argument(
        '--composed',
        action='store_true',
        help='re-run them with the three nodes in one process (the default; same numbers)',
    )
    mode.add_argument(
        '--processes',
        action='store_true',
        help='re-run them with the three nodes as three processes',
    )
    parser.add_argument(
        '--overwrite',
        action='store_true',
        help='replace what an earlier ac_certify wrote to --out',
    )
    parser.add_argument(
        '--resume',
        action='store_true',
        help='complete an interrupted ac_certify in --out: run only its rows marked not run',
    )
    parser.add_argument(
        '--margin', action='append', default=[], choices=MARGIN_EFFECTS, metavar='NAME',
        help=f'find this effect\'s margin by bisection (repeatable; {", ".join(MARGIN_EFFECTS)})',
    )  # fmt: skip
    parser.add_argument(
        '--epsilon',
        type=float,
        default=0.01,
        help='a level holds if the held fraction is ≥ 1 − ε surely (0.01)',
    )
    parser.add_argument(
        '--confidence',
        type=float,
        default=0.95,
        help='1 − δ of the Clopper–Pearson bound (default 0.95)',
    )
    parser.add_argument(
        '--resolution',
        type=float,
        default=None,
        help="the margin's resolution (default: 1 %% of the effect's range)",
    )
    return parser


def build_tune_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog='ac_tune',
        description='`ac_tune`: the gains with the widest certified margin, within effort and '
        'smoothness limits.',
    )
    parser.add_argument(
        'campaign', type=Path, help='campaign YAML with a tune section (config/campaigns/*.yaml)'
    )
    parser.add_argument('--trials', type=int, required=True, help='trials of each search')
    parser.add_argument(
        '--scenarios-per-trial',
        type=int,
        default=None,
        help='training scenarios (default: the campaign\'s tune section)',
    )
    parser.add_argument('--storage', default=None,
                        help=f'SQLAlchemy URL of the study (default: ${STORAGE_ENV}, else '
                        'sqlite in --out); never written to reports or logs')  # fmt: skip
    parser.add_argument('--study-name', default=None, help='default: the campaign name')
    parser.add_argument(
        '-o',
        '--out',
        type=Path,
        default=None,
        help='output directory: report, best gains, study (default: bags/tune/<campaign name>)',
    )
    parser.add_argument('--seed', type=int, default=None, help='default: the campaign\'s')
    parser.add_argument(
        '--certify-scenarios',
        type=int,
        default=200,
        help='fresh scenarios the best gains are certified on (default 200)',
    )
    add_cluster_arguments(parser)
    parser.add_argument(
        '--overwrite',
        action='store_true',
        help='replace the best.yaml, summary.json and report.md an earlier ac_tune wrote to '
        '--out (its study is kept and continued)',
    )
    return parser
