"""`ac_run`: one scenario through the three nodes as processes, recorded and analysed.

    ac_run [--params-file config/sec52.yaml] [--name sec52] [--out bags] [--duration S]

Starts the recorder, ac_trajectory, ac_controller and ac_sim as separate processes on a
ROS domain of the run's own (loopback discovery unless the environment says otherwise),
waits for the plant to finish, stops the others with SIGINT, then writes
`<out>/<name>/metrics.json` and `<out>/<name>/plot.png` and prints the metrics.
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
from pathlib import Path
from typing import Any, Dict, List, Optional

import yaml

from ac_common.domains import claim_domains
from ac_common.parameter_spec import ParameterValueError, node_parameters
from ac_common.paths import share_path
from ac_experiment.experiments import NODE_SPECS, ExperimentError, check_initial_error
from ac_experiment.graph import GraphSpec, run_graph

def _params_of(params_file: Path) -> Dict[str, Dict[str, Any]]:
    data = yaml.safe_load(Path(params_file).read_text()) or {}
    return {node: node_parameters(data, node) for node in NODE_SPECS}


def run_domain_id() -> int:
    """ROS_DOMAIN_ID if the user set it, else a domain claimed for this run."""
    if os.environ.get('ROS_DOMAIN_ID'):
        return int(os.environ['ROS_DOMAIN_ID'])
    return claim_domains(1)[0]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog='ac_run', description=__doc__.splitlines()[0])
    parser.add_argument('--params-file', type=Path, default=None,
                        help='ROS 2 params YAML for the three nodes (default: config/sec52.yaml)')
    parser.add_argument('--name', default='sec52', help='bag name under --out (default: sec52)')
    parser.add_argument('--out', type=Path, default=Path('bags'), help='where bags go (default: bags)')
    parser.add_argument('--duration', type=float, default=None, help='simulated seconds (default: the params file)')
    parser.add_argument('--overwrite', action='store_true', help='replace an existing bag of that name')
    parser.add_argument('--timeout', type=float, default=900.0, help='wall-time limit of the run [s]')
    return parser


def main(argv: Optional[List[str]] = None) -> int:
    args = build_parser().parse_args(argv)
    params_file = args.params_file or share_path('config', 'sec52.yaml')
    bag_dir = args.out / args.name
    if bag_dir.exists():
        if not args.overwrite:
            print(f'ac_run: {bag_dir} exists; choose another --name or pass --overwrite', file=sys.stderr)
            return 2
        shutil.rmtree(bag_dir)
    try:
        check_initial_error(_params_of(params_file))
    except (ExperimentError, ParameterValueError, OSError) as exc:
        print(f'ac_run: {params_file}: {exc}', file=sys.stderr)
        return 2
    args.out.mkdir(parents=True, exist_ok=True)
    overrides = {'ac_sim': {'duration': args.duration}} if args.duration else {}
    domain = run_domain_id()
    print(f'ac_run: {params_file} → {bag_dir} (ROS_DOMAIN_ID={domain})', flush=True)
    result = run_graph(GraphSpec(params_file=params_file, overrides=overrides, bag_dir=bag_dir,
                                 log_dir=args.out / f'{args.name}.log', domain_id=domain,
                                 timeout_sec=args.timeout))
    print(f'ac_run: node graph finished in {result.wall_time:.1f} s wall; exit codes {result.exit_codes}')
    if not result.ok:
        print(result.describe_failure(), file=sys.stderr)
        return 1
    from ac_analysis.analyze import main as analyze
    return analyze([str(bag_dir), '--json', str(bag_dir / 'metrics.json'), '--plot', str(bag_dir / 'plot.png'),
                    '--regression', '--params-file', str(params_file)])


if __name__ == '__main__':
    raise SystemExit(main())
