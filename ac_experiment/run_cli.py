"""`ac_run`: one scenario through the three nodes as processes, recorded and analysed.

    ac_run [--params-file config/sec52.yaml] [--name sec52] [--out bags] [--duration S]
           [--overwrite] [--composed]

Checks the params file and every parameter (as the nodes will, and what only the whole
run knows) before anything starts or any file is touched.  Then starts the recorder,
ac_trajectory, ac_controller and ac_sim as separate processes on a ROS domain of the
run's own (loopback discovery unless the environment says otherwise; an exported
ROS_DOMAIN_ID is used as it is, with a warning), waits for the
plant to finish, stops the others with SIGINT, then writes `<out>/<name>/metrics.json`
and `<out>/<name>/plot.png` and prints the metrics.  An existing `<out>/<name>` is
refused; `--overwrite` removes only what ac_run wrote there (the bag, metrics.json,
plot.png) and refuses a directory that holds anything else.  Bad input: one line, rc 2.
`--composed` runs the three nodes in one `ac_stack` process instead (faster; same numbers).
SIGINT or SIGTERM (once or more): forwarded to the nodes, then to the recorder, each given a
bounded time to close its files; rc 130 and one line saying what was kept.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path
from typing import List, Optional

from ac_common.domains import InvalidDomain, NoFreeDomain, claim_domains, exported_domain_id
from ac_common.paths import share_path
from ac_experiment.arguments import build_run_parser as build_parser
from ac_experiment.experiments import (
    ExperimentError,
    check_duration,
    check_run_parameters,
    read_params_file,
    with_duration,
)
from ac_experiment.graph import DEFAULT_OBSERVERS, GraphResult, GraphSpec, run_graph
from ac_experiment.interrupts import EXIT_INTERRUPTED, interrupted_line, interruptible
from ac_experiment.outputs import ANALYSIS_FILES, OutputError, Outputs, prepare


def run_domain_id() -> int:
    """ROS_DOMAIN_ID if the user set it, else a domain claimed for this run."""
    exported = exported_domain_id()
    return claim_domains(1)[0] if exported is None else exported


def shared_domain_warning(domain: int) -> str:
    """ac_run's warning when it runs on an exported ROS_DOMAIN_ID (used, not replaced)."""
    return (
        f'ac_run: warning: running on the exported ROS_DOMAIN_ID={domain}, as set, not on a '
        f'domain of its own: another run there is a second plant, and both end after '
        f"ac_sim's second_plant_timeout; unset ROS_DOMAIN_ID to have a free domain claimed"
    )


def check_run(params_file: Path, duration: Optional[float]) -> None:
    """ExperimentError, in one line, for anything that would stop the run after it started."""
    if duration is not None:
        check_duration(duration)
    params = read_params_file(params_file)
    try:
        check_run_parameters(with_duration(params, duration))
    except ExperimentError as exc:
        raise ExperimentError(f'params file {params_file}: {exc}') from None


def live_view(host: Optional[str]) -> dict:
    """GraphSpec fields that add the live view (`ac_foxglove` on `host`), or none."""
    if host is None:
        return {}
    return {
        'observers': DEFAULT_OBSERVERS + ('ac_foxglove',),
        'observer_args': {'ac_foxglove': ['--host', host]},
    }


def run_outputs(out: Path, name: str) -> Outputs:
    """What an earlier ac_run left at <out>/<name> (OutputError if it holds anything else)."""
    outputs = Outputs(out)
    outputs.add_bag(out / name, ANALYSIS_FILES)
    return outputs


def kept_bag(bag_dir: Path) -> str:
    """What a stopped run left of its bag, for the last line.

    A recorder keeps metadata.yaml current while it records; its reserve file, removed
    when the bag is closed, tells a closed bag from one it left open.
    """
    open_marks = list(bag_dir.glob('.*.reserve')) if bag_dir.is_dir() else []
    if (bag_dir / 'metadata.yaml').is_file() and not open_marks:
        return f'the bag {bag_dir} (closed, with metadata.yaml)'
    if bag_dir.exists():
        return f'the bag {bag_dir}, not closed (ac_record --recover {bag_dir})'
    return 'no bag (the run had not started)'


def stopped(result: Optional[GraphResult], bag_dir: Path) -> int:
    """The line after a stop signal, and its exit code."""
    kept = kept_bag(bag_dir) if result is not None else 'nothing (no run had started)'
    if result is not None:
        kept += f' and the logs in {result.log_dir}'
    print(interrupted_line('ac_run', kept, 'no analysis'), file=sys.stderr)
    return EXIT_INTERRUPTED


def main(argv: Optional[List[str]] = None) -> int:
    # The first signal raises KeyboardInterrupt outside run_graph (which only records it).
    with interruptible(raising=True):
        try:
            return run(argv)
        except KeyboardInterrupt:
            return stopped(None, Path())


def prepare_run(args, params_file: Path) -> int:
    """The checks and folders before any node starts: the run's domain, or raises."""
    check_run(params_file, args.duration)
    domain = run_domain_id()
    # Last: the first step that touches the disk.
    prepare(run_outputs(args.out, args.name), args.overwrite, 'choose another --name')
    args.out.mkdir(parents=True, exist_ok=True)
    # The logs' folder now: a read-only --out is refused here, before any node starts.
    (args.out / f'{args.name}.log').mkdir(exist_ok=True)
    return domain


def run(argv: Optional[List[str]]) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not (math.isfinite(args.timeout) and args.timeout > 0.0):
        parser.error(f'--timeout must be a positive number of seconds, got {args.timeout:g}')
    params_file = args.params_file or share_path('config', 'sec52.yaml')
    bag_dir = args.out / args.name
    try:
        domain = prepare_run(args, params_file)
    except (ExperimentError, OutputError, NoFreeDomain, InvalidDomain) as exc:
        print(f'ac_run: {exc}', file=sys.stderr)
        return 2
    except OSError as exc:
        print(
            f'ac_run: cannot write {exc.filename or bag_dir}: {exc.strerror or exc} '
            f'(choose another --out)',
            file=sys.stderr,
        )
        return 2
    if exported_domain_id() is not None:  # after every refusal: those are one line each
        print(shared_domain_warning(domain), file=sys.stderr, flush=True)
    overrides = {'ac_sim': {'duration': args.duration}} if args.duration is not None else {}
    print(f'ac_run: {params_file} → {bag_dir} (ROS_DOMAIN_ID={domain})', flush=True)
    result = run_graph(
        GraphSpec(
            params_file=params_file,
            overrides=overrides,
            bag_dir=bag_dir,
            log_dir=args.out / f'{args.name}.log',
            domain_id=domain,
            timeout_sec=args.timeout,
            composed=args.composed,
            **live_view(args.live),
        )
    )
    print(
        f'ac_run: node graph finished in {result.wall_time:.1f} s wall; '
        f'exit codes {result.exit_codes}'
    )
    return finish_run(result, bag_dir, args.out / f'{args.name}.log', params_file)


def finish_run(result: GraphResult, bag_dir: Path, log_dir: Path, params_file: Path) -> int:
    """After the graph: the stop, the failure or the short bag in one line, or the analysis."""
    if result.interrupted:
        return stopped(result, bag_dir)
    if not result.ok:
        print(result.describe_failure(), file=sys.stderr)
        return 1
    short = short_bag(bag_dir, log_dir / 'ac_record.log')
    if short is not None:
        print(f'ac_run: {short}', file=sys.stderr)
        return 1
    from ac_analysis.analyze import main as analyze

    try:
        return analyze_run(analyze, bag_dir, params_file)
    except KeyboardInterrupt:
        return stopped(result, bag_dir)
    except OSError as exc:  # the analysis' own files: a disk that filled after the run
        print(
            f'ac_run: the bag {bag_dir} is complete, but its analysis cannot be written: '
            f'{exc.filename or bag_dir}: {exc.strerror or exc}; run ac_analyze {bag_dir} '
            f'with --json/--plot elsewhere',
            file=sys.stderr,
        )
        return 1


def analyze_run(analyze, bag_dir: Path, params_file: Path) -> int:
    return analyze(
        [
            str(bag_dir),
            '--json',
            str(bag_dir / 'metrics.json'),
            '--plot',
            str(bag_dir / 'plot.png'),
            '--regression',
            '--params-file',
            str(params_file),
        ]
    )


# What the recorder logs when writing stopped (ac_bag.record_node._close).
SHORT_BAG_MARKS = ('is complete but ends early: ', 'is not finished (')


def short_bag(bag_dir: Path, recorder_log: Path) -> Optional[str]:
    """Why and where the bag ends early (a full disk, ...), or None for a whole bag.

    The recorder says that writing stopped; the bag says up to which simulated time it
    holds the run (the newest /joint_states stamp it kept).
    """
    try:
        lines = recorder_log.read_text(errors='replace').splitlines()
    except OSError:
        return None
    reason = next(
        (line.split(mark, 1)[1] for line in lines for mark in SHORT_BAG_MARKS if mark in line),
        None,
    )
    if reason is None:
        return None
    finished = not any(SHORT_BAG_MARKS[1] in line for line in lines)
    from ac_analysis.bag_reader import BagError, BagReader
    from ac_common.interface import JOINT_STATES_TOPIC
    from ac_common.stamps import stamp_to_ns

    newest = None
    try:
        for m in BagReader(bag_dir).messages([JOINT_STATES_TOPIC]):
            stamp = stamp_to_ns(m.message.header.stamp)
            newest = stamp if newest is None else max(newest, stamp)
    except (BagError, OSError):
        pass  # the messages read so far say where it ends
    upto = 'no state' if newest is None else f'the run up to simulated time {newest * 1e-9:.3f} s'
    what = '' if finished else f'; `ac_record --recover {bag_dir}` finishes it'
    return (
        f'the bag {bag_dir} is short: recording stopped ({reason.rstrip(")")}), so it holds '
        f'{upto}{what}; the run itself completed: free space and run again for the whole bag'
    )


if __name__ == '__main__':
    raise SystemExit(main())
