"""`ac_experiment`: run the paper's experiments through the node graph and report.

    ac_experiment list
    ac_experiment run <name> [--out DIR] [--jobs N] [--duration S] [--overwrite]
                   [--composed | --processes]

Every run's parameters are checked first, before anything starts or any file is touched.
For each run it starts the three nodes and the recorder as separate processes on a ROS
domain of the run's own, waits for the end, stops them cleanly and analyses the bag
(`--composed`: the three nodes as one `ac_stack` process, for speed).
Independent runs go in parallel (one per core by default).  Output under
`<out>/<name>/`: one bag per run, `logs/`, `metrics.json`, `report.md` and the figures.
Existing outputs are refused; `--overwrite` removes exactly those (files of a user's own
stay) and refuses a bag directory that holds anything else.  Bad input: one line, rc 2.
Progress (simulated seconds, ETA) goes to stderr: a tqdm bar on a terminal, else a line
every 30 s.  An exported ROS_DOMAIN_ID is not used (a warning says so): each run claims a
free domain.  SIGINT or SIGTERM: every running run's processes are stopped cleanly (their
bags closed), no further run starts, no report; rc 130 and one line saying what was kept.
"""

from __future__ import annotations

import json
import os
import re
import sys
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Dict, List, Optional, TextIO

from tqdm import tqdm

from ac_common.domains import (
    InvalidDomain,
    NoFreeDomain,
    claim_domains,
    exported_domain_id,
    release,
)
from ac_experiment.arguments import build_experiment_parser
from ac_experiment.experiments import (
    Experiment,
    ExperimentError,
    Run,
    available,
    check_duration,
    check_run_parameters,
    load_experiment,
    with_duration,
)
from ac_experiment.graph import (
    NODE_MODULES,
    OBSERVER_MODULES,
    PLANT_PROCESS,
    STACK_PROCESS,
    GraphSpec,
    run_graph,
)
from ac_experiment.interrupts import (
    EXIT_INTERRUPTED,
    INTERRUPTS,
    interrupted_line,
    interruptible,
)
from ac_experiment.outputs import OutputError, Outputs, prepare

LOGGED_PROCESSES = (
    tuple(NODE_MODULES) + (STACK_PROCESS, 'ac_record') + tuple(OBSERVER_MODULES)
)  # run_graph writes logs/<run>/<process>.log

PROGRESS = re.compile(r'simulated ([0-9.]+) s of ([0-9.]+) s')


def bag_name(run: Run) -> str:
    return run.run_id.replace('/', '__')


def run_duration(run: Run, override: Optional[float]) -> float:
    return (
        override
        if override is not None
        else float(run.parameters.get('ac_sim', {}).get('duration', 60.0))
    )


# What a run does after its simulation, as the progress line names it.
SIMULATING, CLOSING, ANALYSING = 'simulating', 'closing', 'analysing'
PHASE_TEXT = {
    CLOSING: 'simulated; waiting for the nodes to stop and every message to reach the bag',
    ANALYSING: 'analysing the bag (metrics and the regression replay of the law)',
}


class Progress:
    """Progress over the simulated seconds of every run, with an ETA, on stderr.

    A tqdm bar on a terminal; elsewhere (a log file, CI) the same line every LOG_PERIOD s,
    so a log is not filled with carriage returns.  Each phase after a run's simulation
    (`PHASE_TEXT`) gets a status line of its own when it starts, and the bar names it.
    """

    LOG_PERIOD = 30.0  # s of wall time between plain lines when stderr is not a terminal
    BAR_FORMAT = '{l_bar}{bar}| {n:.0f}/{total:.0f} sim s [{elapsed}<{remaining}]{postfix}'

    def __init__(
        self,
        runs: List[Run],
        out_dir: Path,
        durations: Dict[str, float],
        stream: Optional[TextIO] = None,
        clock: Callable[[], float] = time.monotonic,
        plant_process: str = PLANT_PROCESS,
    ):
        self.runs, self.out_dir, self.durations = runs, out_dir, durations
        self.plant_log = f'{plant_process}.log'  # where the plant's progress lines go
        self.done: Dict[str, str] = {}
        self.started: Dict[str, bool] = {}
        self.phase: Dict[str, str] = {}  # SIMULATING when absent
        self._lock = threading.Lock()  # runs report their phases from worker threads
        self.stream = stream if stream is not None else sys.stderr
        self.tty = self.stream.isatty()
        self.total = sum(durations.values())
        self.bar = tqdm(
            total=self.total,
            unit='sim s',
            file=self.stream,
            dynamic_ncols=True,
            bar_format=self.BAR_FORMAT,
            disable=not self.tty,
        )
        self.clock = clock
        self._start = clock()
        self._last_print: Optional[float] = None  # the first call prints

    def simulated(self, run: Run) -> float:
        log = self.out_dir / 'logs' / bag_name(run) / self.plant_log
        try:
            matches = PROGRESS.findall(log.read_text(errors='replace'))
        except OSError:
            return 0.0
        return float(matches[-1][0]) if matches else 0.0

    def _progress(self) -> float:
        """Simulated seconds so far: a finished run counts whole, a running one to its log."""
        return sum(
            self.durations[r.run_id] if r.run_id in self.done else self.simulated(r)
            for r in self.runs
        )

    def status(self, text: str) -> None:
        """A line of its own, above the bar on a terminal."""
        with self._lock:
            if self.tty:
                self.bar.write(text, file=self.stream)
            else:
                print(text, file=self.stream, flush=True)

    def enter(self, run: Run, phase: str) -> None:
        """`run` enters `phase` (once: a phase already entered is not announced again)."""
        if self.phase.get(run.run_id) == phase:
            return
        self.phase[run.run_id] = phase
        self.status(f'ac_experiment: {run.run_id}: {PHASE_TEXT[phase]}')

    def _active(self) -> List[Run]:
        return [r for r in self.runs if self.started.get(r.run_id) and r.run_id not in self.done]

    def _watch_simulations(self) -> None:
        """A run whose plant logged its last second is past its simulation."""
        for r in self._active():
            if self.phase.get(r.run_id, SIMULATING) == SIMULATING:
                if self.simulated(r) >= self.durations[r.run_id]:
                    self.enter(r, CLOSING)

    def _postfix(self) -> str:
        active = [
            f'{r.run_id} {self.simulated(r):.0f}/{self.durations[r.run_id]:.0f} s'
            + (
                ''
                if self.phase.get(r.run_id, SIMULATING) == SIMULATING
                else f' {self.phase[r.run_id]}'
            )
            for r in self._active()
        ]
        runs = f'runs {len(self.done)}/{len(self.runs)}'
        return runs + (' · ' + ', '.join(active) if active else '')

    def line(self) -> str:
        """The plain-text line: the bar, simulated seconds, elapsed < ETA, runs."""
        done = min(self._progress(), self.total)
        return tqdm.format_meter(
            done,
            self.total,
            self.clock() - self._start,
            ncols=100,
            bar_format=self.BAR_FORMAT,
            postfix=self._postfix(),
        )

    def show(self, final: bool = False) -> None:
        self._watch_simulations()
        if self.tty:
            # Absolute, not an increment: the logs say how far each run is.
            self.bar.n = min(self._progress(), self.total)
            self.bar.set_postfix_str(self._postfix(), refresh=False)
            self.bar.refresh()
            if final:
                self.bar.close()
            return
        now = self.clock()
        if final or self._last_print is None or now - self._last_print >= self.LOG_PERIOD:
            line = self.line()
            with self._lock:
                print(line, file=self.stream, flush=True)
            self._last_print = now


def written_line(out_dir: Path, bags: List[Path], figures: List[str]) -> str:
    """The last line: what the experiment wrote, and where."""
    drawn = [f for f in figures if (out_dir / f).is_file()]
    parts = [
        f'{len(bags)} bag{"s" if len(bags) != 1 else ""}'
        + (f' ({", ".join(b.name for b in bags)})' if bags else ''),
        'report.md',
        'metrics.json',
        f'figures {", ".join(drawn)} (and an SVG beside each)' if drawn else 'no figures',
        'logs/',
    ]
    return f'ac_experiment: wrote in {out_dir}: ' + '; '.join(parts)


def check_runs(experiment: Experiment, duration: Optional[float]) -> None:
    """ExperimentError for a --duration, or a run under it, that could not run."""
    if duration is None:
        return  # load_experiment checked every run as written
    check_duration(duration)
    for run in experiment.runs:
        try:
            check_run_parameters(with_duration(run.parameters, duration))
        except ExperimentError as exc:
            raise ExperimentError(
                f'run {run.run_id} with --duration {duration:g}: {exc}'
            ) from None


def figure_files(experiment: Experiment) -> List[str]:
    return [f['file'] for f in experiment.figures] + [
        f for s in experiment.sections for f in figure_files(s)
    ]


def experiment_outputs(experiment: Experiment, out_dir: Path) -> Outputs:
    """What an earlier run of this experiment left in out_dir; nothing else there is touched."""
    outputs = Outputs(out_dir)
    figures = figure_files(experiment)
    figures += [str(Path(f).with_suffix('.svg')) for f in figures]  # written beside each PNG
    for name in ['metrics.json', 'report.md'] + figures:
        path = out_dir / name
        if path.resolve().is_relative_to(
            out_dir.resolve()
        ):  # a figure named ../x is not ours to remove
            outputs.add_file(path)
    logs = out_dir / 'logs'
    for run in experiment.runs:
        outputs.add_bag(out_dir / bag_name(run))
        outputs.add_file(logs / f'{bag_name(run)}.params.yaml')
        for process in LOGGED_PROCESSES:
            outputs.add_file(logs / bag_name(run) / f'{process}.log')
        outputs.add_dir(logs / bag_name(run))
    outputs.add_dir(logs)
    return outputs


@dataclass
class Outcomes:
    """What the runs gave, gathered from the worker threads under `lock`."""

    metrics: Dict[str, Dict[str, Any]] = field(default_factory=dict)
    bags: Dict[str, Path] = field(default_factory=dict)
    failures: Dict[str, str] = field(default_factory=dict)
    stopped: List[str] = field(default_factory=list)  # ended by a stop signal, or not started
    lock: threading.Lock = field(default_factory=threading.Lock)

    def fail(self, run_id: str, why: str, progress: 'Progress') -> None:
        with self.lock:
            self.failures[run_id] = why
            progress.done[run_id] = 'failed'


@dataclass(frozen=True)
class RunSettings:
    """What every run of one experiment shares."""

    out_dir: Path
    domains: Dict[str, int]
    durations: Dict[str, float]
    duration: Optional[float]  # --duration, or None for each run's own
    composed: bool


def claim_experiment(experiment: Experiment, out_dir: Path, overwrite: bool) -> Dict[str, int]:
    """A free ROS domain per run, and the output folder prepared (OutputError if not)."""
    exported = exported_domain_id()
    own = set() if exported is None else {exported}
    runs = experiment.runs
    domains = dict(zip((r.run_id for r in runs), claim_domains(len(runs), avoid=own)))
    try:  # the first step that touches the disk, once everything else is known to be fine
        prepare(experiment_outputs(experiment, out_dir), overwrite, 'choose another --out')
        (out_dir / 'logs').mkdir(parents=True, exist_ok=True)
    except BaseException:
        release(domains.values())
        raise
    if exported is not None:  # after every refusal: those are one line each
        print(
            f'ac_experiment: warning: the exported ROS_DOMAIN_ID={exported} is not used: '
            f'each run gets a free domain of its own (so runs never meet), not this one',
            file=sys.stderr,
            flush=True,
        )
    return domains


def run_one(run: Run, settings: RunSettings, progress: 'Progress', outcomes: Outcomes) -> None:
    """One run through the graph, recorded and analysed; its figures into `outcomes`."""
    if INTERRUPTS.requested:
        return
    out_dir = settings.out_dir
    params_file = out_dir / 'logs' / f'{bag_name(run)}.params.yaml'
    params_file.write_text(run.params_yaml())
    bag_dir = out_dir / bag_name(run)
    overrides: Dict[str, Dict[str, object]] = (
        {'ac_sim': {'duration': settings.duration}} if settings.duration is not None else {}
    )
    progress.started[run.run_id] = True
    result = run_graph(
        GraphSpec(
            params_file=params_file,
            overrides=overrides,
            bag_dir=bag_dir,
            log_dir=out_dir / 'logs' / bag_name(run),
            domain_id=settings.domains[run.run_id],
            timeout_sec=120.0 + 20.0 * settings.durations[run.run_id],
            composed=settings.composed,
        )
    )
    if result.interrupted:
        with outcomes.lock:
            outcomes.stopped.append(run.run_id)
        return
    if not result.ok:
        outcomes.fail(run.run_id, result.describe_failure(), progress)
        return
    from ac_analysis.analyze import analyze

    progress.enter(run, ANALYSING)
    try:
        doc = analyze([bag_dir], [run.label], params_file, regression=True, plot=None)
    except (OSError, ValueError) as exc:
        outcomes.fail(run.run_id, f'analysis: {exc}', progress)
        return
    entry = doc['bags'][0]
    entry['run_id'] = run.run_id
    entry['wall_time_s'] = result.wall_time
    with outcomes.lock:
        outcomes.metrics[run.run_id] = entry
        outcomes.bags[run.run_id] = bag_dir
        progress.done[run.run_id] = 'ok'


def report_experiment(experiment: Experiment, outcomes: Outcomes, out_dir: Path,
                      progress: 'Progress') -> int:  # fmt: skip
    """report.md, metrics.json and the figures; the claims and what was written, printed."""
    from ac_experiment.report import write_report

    runs, bags, failures = experiment.runs, outcomes.bags, outcomes.failures
    figures = figure_files(experiment)
    progress.status(
        f'ac_experiment: drawing {len(figures)} figures and writing report.md and metrics.json'
    )
    claims = write_report(experiment, outcomes.metrics, bags, out_dir, failures)
    document = {
        'experiment': experiment.name,
        'runs': [outcomes.metrics.get(r.run_id) for r in runs],
        'claims': claims,
        'failures': failures,
    }
    (out_dir / 'metrics.json').write_text(json.dumps(document, indent=2) + '\n')
    results = [c for cs in claims.values() for c in cs]
    for c in results:
        print(f"  {'PASS' if c['passed'] else 'FAIL'}  {c['paper']}\n        {c['measured']}")
    print(
        f'ac_experiment: {sum(c["passed"] for c in results)}/{len(results)} claims PASS; '
        f'report: {out_dir / "report.md"}'
    )
    print(written_line(out_dir, [bags[r.run_id] for r in runs if r.run_id in bags], figures))
    for run_id, why in failures.items():
        print(f'ac_experiment: run {run_id} failed: {why}', file=sys.stderr)
    return 1 if failures else 0


def run_experiment(
    name: str,
    out: Path,
    jobs: int,
    duration: Optional[float],
    overwrite: bool = False,
    composed: bool = False,
) -> int:
    experiment = load_experiment(name)
    check_runs(experiment, duration)
    out_dir = out / experiment.name
    runs = experiment.runs
    domains = claim_experiment(experiment, out_dir, overwrite)
    durations = {r.run_id: run_duration(r, duration) for r in runs}
    settings = RunSettings(out_dir, domains, durations, duration, composed)
    progress = Progress(
        runs, out_dir, durations, plant_process=STACK_PROCESS if composed else PLANT_PROCESS
    )
    outcomes = Outcomes()
    print(
        f'ac_experiment: {experiment.description}: {len(runs)} runs, {jobs} at a time → {out_dir}',
        flush=True,
    )
    with ThreadPoolExecutor(max_workers=jobs) as pool:
        futures = [pool.submit(run_one, r, settings, progress, outcomes) for r in runs]
        while not all(f.done() for f in futures):
            progress.show()
            time.sleep(0.5)
        for f in futures:
            f.result()
    progress.show(final=True)
    release(domains.values())
    if INTERRUPTS.requested:
        finished = sorted(outcomes.bags.values())
        print(interrupted_runs(out_dir, finished, outcomes.stopped), file=sys.stderr)
        return EXIT_INTERRUPTED
    return report_experiment(experiment, outcomes, out_dir, progress)


def interrupted_runs(out_dir: Path, finished: List[Path], stopped: List[str]) -> str:
    """The last line after a stop signal: the bags kept, the runs stopped, no report."""
    kept = f'{len(finished)} finished runs\' bags in {out_dir}'
    if stopped:
        kept += f', the closed bags of the {len(stopped)} stopped ({", ".join(stopped)})'
    return interrupted_line('ac_experiment', kept, 'no report written, the other runs not run')


def main(argv: Optional[List[str]] = None) -> int:
    with interruptible():  # recorded only: each run's run_graph stops its processes
        return parse_and_run(argv)


def parse_and_run(argv: Optional[List[str]]) -> int:
    parser = build_experiment_parser()
    args = parser.parse_args(argv)
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    if args.command == 'run' and args.jobs < 1:
        parser.error('--jobs must be ≥ 1')
    try:
        if args.command == 'list':
            for name in available():
                print(f'{name:10} {load_experiment(name).description}')
            return 0
        return run_experiment(
            args.name, args.out, args.jobs, args.duration, args.overwrite, args.composed
        )
    except (ExperimentError, OutputError, NoFreeDomain, InvalidDomain) as exc:
        print(f'ac_experiment: {exc}', file=sys.stderr)
        return 2
    except OSError as exc:  # creating the output directory
        print(f'ac_experiment: {exc.filename or args.out}: {exc.strerror or exc}', file=sys.stderr)
        return 2


if __name__ == '__main__':
    raise SystemExit(main())
