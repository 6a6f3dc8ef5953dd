"""`ac_certify`: whether the bound holds for every plant of an uncertainty class, how surely.

    ac_certify CAMPAIGN.yaml [-n N] [--seed S] [--out DIR] [--scheduler tcp://HOST:8786]
               [--workers W] [--in-process] [--chunk-size C] [--rerun-worst K]
               [--composed | --processes] [--overwrite]
               [--margin NAME ...] [--epsilon E] [--confidence C] [--resolution R]

Draws N scenarios of the campaign (scenario 0 is its base run, scenario i is drawn from
(seed, i) alone), runs them in the batch simulator in chunks on Dask (a LocalCluster on
127.0.0.1 sized to the cores by default, or the scheduler given) and writes to DIR:
results.parquet (or results.csv), summary.json, report.md, the figures
margin_histogram.* and margin_vs_parameters.*, and worst/: the K worst scenarios as
params files, each re-run through the node graph (recorded, composed unless --processes,
RERUN_PARALLEL at a time, each on a ROS domain of its own) to check that the graph
reproduces the batch's figure; `--rerun-worst 0` skips them, and the report says so.
A progress bar with an ETA goes to stderr; Ctrl-C stops
the campaign and writes what is done.  Bad input: one line, rc 2.

With --margin NAME (payload, coulomb_friction, delay, actuator_lag; repeatable) it finds
each effect's margin instead (`ac_experiment.margin_outputs`): margins.json, margins.md
and margin_NAME.png/svg.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import sys
import time
from pathlib import Path
from typing import Any, Dict, List, Optional, Tuple

import numpy as np

from ac_batch.campaign import Campaign, CampaignError, load_campaign, params_yaml
from ac_batch.compiled_batch import RESULT_COLUMNS
from ac_batch.engine import ChunkResults, default_chunk_size, make_engine, run_chunks
from ac_batch.margins import EFFECTS
from ac_experiment.arguments import build_certify_parser as build_parser
from ac_experiment.batch_outputs import (
    certificate,
    held_sentence,
    nothing_left_on_refusal,
    read_table,
    refusal_text,
    table_rows,
    write_figures,
    write_json,
    write_table,
)
from ac_experiment.interrupts import (
    EXIT_INTERRUPTED,
    INTERRUPTS,
    interrupted_line,
    interruptible,
)
from ac_experiment.margin_outputs import MARGIN_OUTPUTS, certify_margins

SCHEDULER = re.compile(r'^(tcp|tls|inproc|ucx)://[^\s/]+$')
OUTPUTS = ('results.parquet', 'results.csv', 'summary.json', 'report.md',
           'margin_histogram.png', 'margin_histogram.svg', 'margin_vs_parameters.png',
           'margin_vs_parameters.svg', 'worst', *MARGIN_OUTPUTS,
           *(f'margin_{n}.{e}' for n in EFFECTS for e in ('png', 'svg')))  # fmt: skip
# The node graph reproduces the offline loop to 1e-9 rad (README); the ratio likewise.
GRAPH_TOLERANCE = 1e-9
RERUN_PARALLEL = 2  # worst-scenario re-runs through the graph at a time (2 cores; 3 took longer)


def check_args(parser: argparse.ArgumentParser, args) -> None:
    if args.scenarios is not None and args.scenarios < 1:
        parser.error(f'-n must be ≥ 1, got {args.scenarios}')
    if args.seed is not None and args.seed < 0:
        parser.error(f'--seed must be ≥ 0, got {args.seed}')
    if args.chunk_size is not None and args.chunk_size < 1:
        parser.error(f'--chunk-size must be ≥ 1, got {args.chunk_size}')
    if args.workers is not None and args.workers < 1:
        parser.error(f'--workers must be ≥ 1, got {args.workers}')
    if args.rerun_worst < 0:
        parser.error(f'--rerun-worst must be ≥ 0, got {args.rerun_worst}')
    if args.scheduler is not None and not SCHEDULER.match(args.scheduler):
        parser.error(f'--scheduler must look like tcp://HOST:PORT, got {args.scheduler!r}')
    if args.scheduler is not None and args.in_process:
        parser.error('--scheduler and --in-process exclude each other')
    if not 0.0 < args.epsilon < 1.0:
        parser.error(f'--epsilon must be in (0, 1), got {args.epsilon}')
    if not 0.0 < args.confidence < 1.0:
        parser.error(f'--confidence must be in (0, 1), got {args.confidence}')
    if args.resolution is not None and not args.resolution > 0.0:
        parser.error(f'--resolution must be > 0, got {args.resolution}')
    if args.resume and args.overwrite:
        parser.error('--resume and --overwrite exclude each other')
    if args.resume and args.margin:
        parser.error('--resume completes a certificate; a --margin search starts anew')


def prepare_out(out: Path, overwrite: bool) -> None:
    """Create `out`; refuse one that holds anything but our outputs, or ours without overwrite."""
    if out.exists():
        present = [p.name for p in out.iterdir()]
        foreign = [p for p in present if p not in OUTPUTS]
        if foreign:
            raise CampaignError(f'{out} holds {foreign[0]!r}, which ac_certify did not write')
        if present and not overwrite:
            raise CampaignError(f'{out} holds an earlier result; use --overwrite or another --out')
        for name in present:
            path = out / name
            shutil.rmtree(path) if path.is_dir() else path.unlink()
    out.mkdir(parents=True, exist_ok=True)


def progress_bar(total: int, description: str):
    from tqdm import tqdm

    return tqdm(total=total, unit='scenario', desc=description, file=sys.stderr,
                mininterval=1.0, dynamic_ncols=True)  # fmt: skip


def run_campaign(
    campaign: Campaign, count: int, seed: int, engine, chunk_size: Optional[int],
    earlier: Optional[ChunkResults] = None,
):  # fmt: skip
    """(results, interrupted, wall seconds) of scenarios 0 … count − 1 on `engine`."""
    size = chunk_size or default_chunk_size(count, engine.workers)
    t0 = time.monotonic()
    with progress_bar(count, 'ac_certify') as bar:
        if earlier is not None:
            bar.update(int(np.count_nonzero(earlier.done)))
        results, interrupted = run_chunks(
            engine, campaign, seed, count, size, bar.update, earlier=earlier,
            raising=INTERRUPTS.raising_here,
        )  # fmt: skip
    return results, interrupted, time.monotonic() - t0


def earlier_results(out: Path, args) -> Tuple[ChunkResults, int, int]:
    """(results, scenarios, seed) of the interrupted ac_certify in `out`, for --resume."""
    summary_path = out / 'summary.json'
    if not summary_path.is_file():
        raise CampaignError(f'{out}: nothing to resume (no summary.json of an ac_certify)')
    summary = json.loads(summary_path.read_text())
    if Path(summary['campaign']).resolve() != Path(args.campaign).resolve():
        raise CampaignError(
            f"{out} holds a run of {summary['campaign']}, not of {args.campaign}; "
            f'resume it with that campaign'
        )
    count, seed = int(summary['scenarios_requested']), int(summary['seed'])
    for given, kept, flag in ((args.scenarios, count, '-n'), (args.seed, seed, '--seed')):
        if given is not None and given != kept:
            raise CampaignError(f'{out} was run with {flag} {kept}; --resume keeps it')
    table = read_table(out / summary['results'])
    done = np.asarray([str(v) == 'True' for v in table['run']], dtype=bool)
    if done.size != count:
        raise CampaignError(f"{out / summary['results']}: {done.size} rows, not {count}")
    if done.all():
        raise CampaignError(f'{out}: every scenario is already run; nothing to resume')
    values = np.column_stack([np.asarray(table[c], dtype=float) for c in RESULT_COLUMNS])
    values[~done] = np.nan
    shutil.rmtree(out / 'worst', ignore_errors=True)  # drawn again from all the rows
    return ChunkResults(values, done), count, seed


def worst_indices(margin: np.ndarray, done: np.ndarray, k: int) -> List[int]:
    """The k scenarios of smallest margin among those run (NaN counts as the worst)."""
    keyed = np.where(np.isfinite(margin), margin, -np.inf)
    order = [int(i) for i in np.argsort(keyed, kind='stable') if done[i]]
    return order[:k]


def write_worst(out: Path, campaign: Campaign, seed: int, indices: List[int]) -> List[Path]:
    folder = out / 'worst'
    folder.mkdir(exist_ok=True)
    paths = []
    for rank, i in enumerate(indices, 1):
        path = folder / f'scenario_{i}.yaml'
        path.write_text(params_yaml(
            campaign.scenario(i, seed),
            f'Scenario {i} of {campaign.path.name} (seed {seed}), the {rank}. worst margin.\n'
            f'Run it through the node graph: ac_run --params-file {path.name}',
        ))  # fmt: skip
        paths.append(path)
    return paths


def rerun_through_graph(params_file: Path, composed: bool, domain_id: int) -> Dict[str, Any]:
    """Run one params file through the node graph, recorded; its per-joint max |e|/ϑ."""
    from ac_analysis.analyze import analyze
    from ac_experiment.graph import GraphSpec, run_graph

    bag = params_file.with_suffix('')
    result = run_graph(GraphSpec(
        params_file=params_file, bag_dir=bag, log_dir=bag.with_name(bag.name + '.log'),
        domain_id=domain_id, timeout_sec=900.0, composed=composed,
        observers=(),  # the bound is judged on the bag: no view of the crane is needed
    ))  # fmt: skip
    if not result.ok:
        return {'ok': False, 'failure': result.describe_failure().splitlines()[0]}
    document = analyze([bag], [bag.name], params_file, False, None)
    joints = document['bags'][0]['joints']
    return {'ok': True, 'bag': str(bag), 'wall_s': result.wall_time,
            'max_ratio': [j['max_bound_ratio'] for j in joints]}  # fmt: skip


def check_worst(worst: List[Dict[str, Any]], columns, composed: bool) -> Dict[str, Any]:
    """Add each re-run's graph figures and whether they equal the batch's (in place).

    RERUN_PARALLEL re-runs at a time, each on a ROS domain claimed for it (never the
    caller's own, so no re-run meets another's nodes); what was run, for the report.
    """
    from concurrent.futures import ThreadPoolExecutor

    from ac_common.domains import claim_domains, release

    mode = 'composed' if composed else 'three processes'
    own = {int(os.environ['ROS_DOMAIN_ID'])} if os.environ.get('ROS_DOMAIN_ID') else set()
    domains = claim_domains(len(worst), avoid=own)
    start = time.monotonic()
    try:
        with ThreadPoolExecutor(max_workers=RERUN_PARALLEL) as pool:
            graphs = list(pool.map(
                lambda job: _rerun(job[0], len(worst), job[1], composed, job[2]),
                [(rank, entry, domain)
                 for rank, (entry, domain) in enumerate(zip(worst, domains), 1)],
            ))  # fmt: skip
    finally:
        release(domains)
    for entry, graph in zip(worst, graphs):
        if graph is not None:  # None: a stop signal came before it started
            _compare(entry, graph, columns)
    return {'runs': len(worst), 'mode': mode, 'parallel': RERUN_PARALLEL,
            'wall_s': time.monotonic() - start}  # fmt: skip


def _rerun(rank: int, total: int, entry: Dict[str, Any], composed: bool, domain: int):
    if INTERRUPTS.requested:  # a re-run was stopped: the others are not started
        return None
    print(f"ac_certify: re-running scenario {entry['scenario']} through the node graph "
          f'({rank} of {total}, recorded)', flush=True)  # fmt: skip
    return rerun_through_graph(Path(entry['params_file']), composed, domain)


def _compare(entry: Dict[str, Any], graph: Dict[str, Any], columns) -> None:
    """The re-run's figures beside the batch's, and whether they agree (in place)."""
    entry['graph'] = graph
    i = entry['row']
    batch = [float(columns['max_ratio_1'][i]), float(columns['max_ratio_2'][i])]
    if graph['ok']:
        diff = max(abs(a - b) for a, b in zip(graph['max_ratio'], batch))
        entry['graph_difference'] = diff
        entry['reproduced'] = bool(diff <= GRAPH_TOLERANCE)
    else:
        entry['reproduced'] = False


def reruns_sentence(reruns: Dict[str, Any]) -> str:
    """What the report says of the worst scenarios' runs through the node graph."""
    if reruns.get('skipped'):
        return f"Not re-run through the node graph: skipped ({reruns['skipped']})."
    return (
        f"The {reruns['runs']} worst re-run through the node graph, recorded: "
        f"{reruns['mode']}, {reruns['parallel']} at a time, {reruns['wall_s']:.1f} s wall."
    )


def report_text(summary: Dict[str, Any]) -> str:
    cert = summary['certificate']
    lines = [
        f"# ac_certify: {summary['campaign']}",
        '',
        summary['description'] or '',
        '',
        f"**{held_sentence(cert)}.**",
        '',
        f"- scenarios: {cert['scenarios_run']} run of {summary['scenarios_requested']} asked"
        + (
            f" (interrupted: {summary['scenarios_requested'] - cert['scenarios_run']} not run; "
            f'`--resume` runs them)'
            if summary['interrupted']
            else ''
        )
        + f", seed {summary['seed']}; engine: {summary['engine']}; "
        f"{summary['wall_s']:.1f} s wall",
    ]
    if cert['scenarios_run']:
        q = cert['margin_quantiles']
        lines.append(
            f"- worst margin 1 − max|e|/ϑ: {cert['worst_margin']:.4f}; quantiles 1 %: "
            f"{q['q01']:.4f}, 5 %: {q['q05']:.4f}, median: {q['q50']:.4f}"
        )
    zero = summary.get('scenario_0')
    if zero:
        lines.append(
            f"- scenario 0 (the base run): max|e|/ϑ {zero['max_ratio_1']:.4f} main, "
            f"{zero['max_ratio_2']:.4f} aux"
        )
    lines += ['', '![worst margin](margin_histogram.png)', '',
              '![margin against each drawn parameter](margin_vs_parameters.png)', '',
              '## Worst scenarios', '', reruns_sentence(summary['graph_reruns']), '',
              '| scenario | margin | max\\|e\\|/ϑ main | aux | node graph | reproduced |',
              '| --- | --- | --- | --- | --- | --- |']  # fmt: skip
    for w in summary['worst']:
        graph = w.get('graph')
        if graph is None:
            shown, ok = 'not re-run', '–'
        elif graph['ok']:
            shown = ', '.join(f'{r:.6f}' for r in graph['max_ratio'])
            ok = (
                f"yes (Δ {w['graph_difference']:.1e})"
                if w['reproduced']
                else (f"**no** (Δ {w['graph_difference']:.1e})")
            )
        else:
            shown, ok = f"failed: {graph['failure']}", '**no**'
        lines.append(
            f"| {w['scenario']} (`worst/{Path(w['params_file']).name}`) | {w['margin']:.4f} | "
            f"{w['max_ratio_1']:.6f} | {w['max_ratio_2']:.6f} | {shown} | {ok} |"
        )
    return '\n'.join(lines) + '\n'


def certify(args) -> int:
    campaign = load_campaign(args.campaign)
    out = args.out or Path('bags') / 'certify' / args.campaign.stem
    earlier = None
    if args.resume:
        earlier, count, seed = earlier_results(out, args)
    else:
        count = args.scenarios or campaign.scenarios
        seed = campaign.seed if args.seed is None else args.seed
        prepare_out(out, args.overwrite)
    if args.margin:
        with make_engine(args.scheduler, args.workers, args.in_process) as engine:
            with INTERRUPTS.raising_here():  # the bisection's campaigns wait in Dask
                return certify_margins(args, campaign, count, seed, out, engine)
    with make_engine(args.scheduler, args.workers, args.in_process) as engine:
        engine_name = engine.description
        results, interrupted, wall = run_campaign(
            campaign, count, seed, engine, args.chunk_size, earlier
        )
    indices = list(range(count))
    drawn = [campaign.drawn(campaign.scenario(i, seed)) for i in indices]
    result = results.result()
    columns = table_rows(indices, drawn, result, results.done)
    table_path = write_table(out, columns)
    write_figures(out, columns, [n for n in drawn[0]] if drawn else [])
    worst_rows = worst_indices(result.margin, results.done, max(args.rerun_worst, 3))
    files = write_worst(out, campaign, seed, worst_rows)
    worst = [
        {'scenario': i, 'row': i, 'params_file': str(f), 'margin': float(result.margin[i]),
         'max_ratio_1': float(columns['max_ratio_1'][i]),
         'max_ratio_2': float(columns['max_ratio_2'][i])}
        for i, f in zip(worst_rows, files)
    ]  # fmt: skip
    summary = {
        'campaign': str(args.campaign),
        'description': campaign.description,
        'seed': seed,
        'scenarios_requested': count,
        'interrupted': interrupted,
        'engine': engine_name,
        'wall_s': wall,
        'results': table_path.name,
        'certificate': certificate(result, results.done),
        'scenario_0': (
            {k: float(columns[k][0]) for k in ('max_ratio_1', 'max_ratio_2', 'margin')}
            if results.done[0]
            else None
        ),
        'worst': worst,
        'graph_reruns': rerun_worst(args, worst, columns, interrupted),
    }
    return report_certificate(args, summary, out, table_path.name)


def rerun_worst(args, worst: List[Dict[str, Any]], columns, interrupted: bool) -> Dict[str, Any]:
    """The worst scenarios through the node graph (`check_worst`), or why they were not."""
    if interrupted:
        return {'runs': 0, 'skipped': 'the campaign was interrupted'}
    if INTERRUPTS.requested:
        return {'runs': 0, 'skipped': f'stopped by {INTERRUPTS.describe()} after the campaign'}
    if args.rerun_worst == 0:
        return {'runs': 0, 'skipped': '--rerun-worst 0'}
    return check_worst(worst[: args.rerun_worst], columns, not args.processes)


def report_certificate(args, summary: Dict[str, Any], out: Path, table_name: str) -> int:
    """summary.json and report.md, the certificate's line, and the exit code."""
    write_json(out / 'summary.json', summary)
    (out / 'report.md').write_text(report_text(summary))
    print(f"ac_certify: {held_sentence(summary['certificate'])}; wrote {out}")
    interrupted = summary['interrupted']
    if interrupted:
        not_run = summary['scenarios_requested'] - summary['certificate']['scenarios_run']
        print(
            f'ac_certify: interrupted: {not_run} scenarios not run (marked so in '
            f'{table_name}); ac_certify {args.campaign} --out {out} --resume runs them'
        )
    not_reproduced = [w for w in summary['worst'] if w.get('reproduced') is False]
    if not_reproduced:
        print(f'ac_certify: the node graph did not reproduce scenario '
              f"{not_reproduced[0]['scenario']}", file=sys.stderr)  # fmt: skip
        return 1
    if interrupted or INTERRUPTS.requested:
        print(interrupted_line('ac_certify', f'the scenarios run so far in {out}'),
              file=sys.stderr)  # fmt: skip
        return EXIT_INTERRUPTED
    return 0


def main(argv: Optional[List[str]] = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    check_args(parser, args)
    args.out = args.out or Path('bags') / 'certify' / args.campaign.stem
    refusals = (CampaignError, OSError)
    # A SIGINT or SIGTERM is recorded; only inside the campaign's wait in Dask does the
    # first raise a KeyboardInterrupt (`run_chunks`), so the rows done are kept wherever it
    # lands.  A further one is only recorded: no traceback.
    with interruptible():
        try:
            with nothing_left_on_refusal(args.out, refusals):
                return certify(args)
        except KeyboardInterrupt:
            print(interrupted_line('ac_certify', 'nothing more than it wrote'), file=sys.stderr)
            return EXIT_INTERRUPTED
        except refusals as exc:
            print(f'ac_certify: {refusal_text(exc)}', file=sys.stderr)
            return 2


if __name__ == '__main__':
    raise SystemExit(main())
