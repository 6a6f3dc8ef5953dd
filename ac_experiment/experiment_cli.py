"""`ac_experiment`: run the paper's experiments through the node graph and report.

    ac_experiment list
    ac_experiment run <name> [--out DIR] [--jobs N] [--duration S]

For each run it starts the three nodes and the recorder as separate processes on a ROS
domain of the run's own, waits for the end, stops them cleanly and analyses the bag.
Independent runs go in parallel (one per core by default).  Output under
`<out>/<name>/`: one bag per run, `metrics.json`, `report.md` and the figures.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import sys
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any, Dict, List, Optional

from ac_common.domains import NoFreeDomain, claim_domains, release
from ac_experiment.experiments import ExperimentError, Run, available, load_experiment
from ac_experiment.graph import GraphSpec, run_graph

PROGRESS = re.compile(r'simulated ([0-9.]+) s of ([0-9.]+) s')


def bag_name(run: Run) -> str:
    return run.run_id.replace('/', '__')


def run_duration(run: Run, override: Optional[float]) -> float:
    return override if override is not None else float(run.parameters.get('ac_sim', {}).get('duration', 60.0))


class Progress:
    """A one-line progress bar (runs done, simulated seconds of the runs under way)."""

    def __init__(self, runs: List[Run], out_dir: Path, durations: Dict[str, float]):
        self.runs, self.out_dir, self.durations = runs, out_dir, durations
        self.done: Dict[str, str] = {}
        self.started: Dict[str, bool] = {}
        self.tty = sys.stdout.isatty()
        self._last_line = ''
        self._last_print = 0.0

    def simulated(self, run: Run) -> float:
        log = self.out_dir / 'logs' / bag_name(run) / 'ac_sim.log'
        try:
            matches = PROGRESS.findall(log.read_text(errors='replace'))
        except OSError:
            return 0.0
        return float(matches[-1][0]) if matches else 0.0

    def line(self) -> str:
        total = sum(self.durations.values())
        sim = sum(self.durations[r.run_id] if r.run_id in self.done else self.simulated(r) for r in self.runs)
        width = 30
        filled = int(width * sim / total) if total else width
        active = [f'{r.run_id} {self.simulated(r):.0f}/{self.durations[r.run_id]:.0f} s'
                  for r in self.runs if self.started.get(r.run_id) and r.run_id not in self.done]
        return (f"[{'#' * filled}{'.' * (width - filled)}] runs {len(self.done)}/{len(self.runs)} · "
                f"simulated {sim:.0f}/{total:.0f} s" + (' · ' + ', '.join(active) if active else ''))

    def show(self, final: bool = False) -> None:
        text = self.line()
        now = time.monotonic()
        if self.tty:
            print('\r' + text.ljust(len(self._last_line)), end='\n' if final else '', flush=True)
        elif final or text != self._last_line and now - self._last_print > 10.0:
            print(text, flush=True)
            self._last_print = now
        self._last_line = text


def run_experiment(name: str, out: Path, jobs: int, duration: Optional[float]) -> int:
    experiment = load_experiment(name)
    out_dir = out / experiment.name
    if out_dir.exists():
        shutil.rmtree(out_dir)
    (out_dir / 'logs').mkdir(parents=True)
    runs = experiment.runs
    durations = {r.run_id: run_duration(r, duration) for r in runs}
    progress = Progress(runs, out_dir, durations)
    own = {int(os.environ['ROS_DOMAIN_ID'])} if os.environ.get('ROS_DOMAIN_ID') else set()
    domains = dict(zip((r.run_id for r in runs), claim_domains(len(runs), avoid=own)))
    metrics: Dict[str, Dict[str, Any]] = {}
    bags: Dict[str, Path] = {}
    failures: Dict[str, str] = {}
    lock = threading.Lock()
    print(f'ac_experiment: {experiment.description}: {len(runs)} runs, {jobs} at a time → {out_dir}', flush=True)

    def one(run: Run) -> None:
        params_file = out_dir / 'logs' / f'{bag_name(run)}.params.yaml'
        params_file.write_text(run.params_yaml())
        bag_dir = out_dir / bag_name(run)
        overrides = {'ac_sim': {'duration': duration}} if duration is not None else {}
        progress.started[run.run_id] = True
        result = run_graph(GraphSpec(params_file=params_file, overrides=overrides, bag_dir=bag_dir,
                                     log_dir=out_dir / 'logs' / bag_name(run), domain_id=domains[run.run_id],
                                     timeout_sec=120.0 + 20.0 * durations[run.run_id]))
        if not result.ok:
            with lock:
                failures[run.run_id] = result.describe_failure()
                progress.done[run.run_id] = 'failed'
            return
        from ac_analysis.analyze import analyze
        try:
            doc = analyze([bag_dir], [run.label], params_file, regression=True, plot=None)
        except (OSError, ValueError) as exc:
            with lock:
                failures[run.run_id] = f'analysis: {exc}'
                progress.done[run.run_id] = 'failed'
            return
        entry = doc['bags'][0]
        entry['run_id'] = run.run_id
        entry['wall_time_s'] = result.wall_time
        with lock:
            metrics[run.run_id] = entry
            bags[run.run_id] = bag_dir
            progress.done[run.run_id] = 'ok'

    with ThreadPoolExecutor(max_workers=jobs) as pool:
        futures = [pool.submit(one, r) for r in runs]
        while not all(f.done() for f in futures):
            progress.show()
            time.sleep(0.5)
        for f in futures:
            f.result()
    progress.show(final=True)
    release(domains.values())

    from ac_experiment.report import write_report
    claims = write_report(experiment, metrics, bags, out_dir, failures)
    (out_dir / 'metrics.json').write_text(json.dumps(
        {'experiment': experiment.name, 'runs': [metrics.get(r.run_id) for r in runs], 'claims': claims,
         'failures': failures}, indent=2) + '\n')
    results = [c for cs in claims.values() for c in cs]
    for c in results:
        print(f"  {'PASS' if c['passed'] else 'FAIL'}  {c['paper']}\n        {c['measured']}")
    print(f'ac_experiment: {sum(c["passed"] for c in results)}/{len(results)} claims PASS; '
          f'report: {out_dir / "report.md"}')
    if failures:
        for run_id, why in failures.items():
            print(f'ac_experiment: run {run_id} failed: {why}', file=sys.stderr)
        return 1
    return 0


def main(argv: Optional[List[str]] = None) -> int:
    parser = argparse.ArgumentParser(prog='ac_experiment', description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest='command', required=True)
    sub.add_parser('list', help='the experiments in config/experiments')
    run = sub.add_parser('run', help='run an experiment and write its report')
    run.add_argument('name', help='experiment name (config/experiments/<name>.yaml) or a path to one')
    run.add_argument('--out', type=Path, default=Path('bags'), help='output directory (default: bags)')
    run.add_argument('--jobs', type=int, default=os.cpu_count() or 1, help='runs in parallel (default: cores)')
    run.add_argument('--duration', type=float, default=None,
                     help='simulated seconds per run, overriding the params (for a quick look)')
    args = parser.parse_args(argv)
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    if args.command == 'list':
        for name in available():
            print(f'{name:10} {load_experiment(name).description}')
        return 0
    if args.jobs < 1:
        parser.error('--jobs must be ≥ 1')
    try:
        return run_experiment(args.name, args.out, args.jobs, args.duration)
    except (ExperimentError, NoFreeDomain) as exc:
        print(f'ac_experiment: {exc}', file=sys.stderr)
        return 2


if __name__ == '__main__':
    raise SystemExit(main())
