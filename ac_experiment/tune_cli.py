"""`ac_tune`: the gains with the widest certified margin, within effort and smoothness limits.

    ac_tune CAMPAIGN.yaml --trials T [--scenarios-per-trial N] [--storage URL] [-o|--out DIR]
            [--seed S] [--certify-scenarios M] [--scheduler tcp://HOST:8786] [--workers W]
            [--in-process] [--overwrite]

Searches ξ, κ, k1, k2 and φ within the campaign's `tune` ranges (never the bound) with
Optuna (TPE, or CMA-ES), and a random search of the same budget for comparison, each
trial scored on the same N training scenarios (`ac_batch.tuning`).  The studies persist
in Optuna's RDB storage: --storage, else $AC_TUNE_STORAGE, else sqlite in DIR; the URL
may hold credentials, so it is written nowhere.  Writes to DIR: best.yaml (an
ac_controller params file the node loads as it is), summary.json and report.md, which
certifies the best gains of both searches and the campaign's own (the paper's) on M fresh
scenarios and compares them.  Bad input: one line, rc 2.
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path
from typing import Any, Dict, List, Mapping, Optional

import numpy as np
import yaml

from ac_batch.campaign import TUNABLE_GAINS, Campaign, CampaignError, load_campaign
from ac_batch.engine import make_engine, run_table
from ac_batch.simulate import BatchResult
from ac_batch.table import ScenarioTable, node_values
from ac_batch.tuning import (
    controller_overrides,
    evaluate_gains,
    masked,
    open_study,
    run_study,
    score_batch,
    search_space,
    with_gains,
)
from ac_experiment.arguments import STORAGE_ENV
from ac_experiment.arguments import build_tune_parser as build_parser
from ac_experiment.batch_outputs import (
    certificate,
    held_sentence,
    nothing_left_on_refusal,
    refusal_text,
    write_json,
)
from ac_experiment.certify_cli import SCHEDULER
from ac_experiment.interrupts import EXIT_INTERRUPTED, interrupted_line, interruptible

GAIN_NAMES = TUNABLE_GAINS  # the controller's runtime-tunable gains


def check_args(parser, args) -> None:
    for name in ('trials', 'scenarios_per_trial', 'certify_scenarios', 'workers'):
        value = getattr(args, name)
        if value is not None and value < 1:
            parser.error(f'--{name.replace("_", "-")} must be ≥ 1, got {value}')
    if args.scheduler is not None and not SCHEDULER.match(args.scheduler):
        parser.error(f'--scheduler must look like tcp://HOST:PORT, got {args.scheduler!r}')


REPORT_FILES = ('best.yaml', 'summary.json', 'report.md')  # what a run replaces in --out


def prepare_out(out: Path, overwrite: bool) -> None:
    """Create `out`; an earlier result there is replaced only with --overwrite."""
    earlier = [name for name in REPORT_FILES if (out / name).exists()]
    if earlier and not overwrite:
        raise CampaignError(
            f'{out} holds an earlier result ({", ".join(earlier)}); '
            'use --overwrite (the study is kept and continued) or another --out'
        )
    out.mkdir(parents=True, exist_ok=True)


def storage_url(option: Optional[str], out: Path) -> str:
    """--storage, else $AC_TUNE_STORAGE, else a sqlite file in `out`."""
    url = option or os.environ.get(STORAGE_ENV)
    return url or f'sqlite:///{(out / "study.db").resolve()}'


class Evaluator:
    """A table's figures on the engine, in chunks (the tuning batches)."""

    def __init__(self, engine):
        self.engine = engine

    def __call__(self, table: ScenarioTable) -> BatchResult:
        return run_table(self.engine, table)


def paper_gains(campaign: Campaign) -> Dict[str, Any]:
    """The campaign's own gains (scenario 0's controller), for the comparison."""
    values = node_values(campaign.scenario(0), 'ac_controller')
    return {name: values[name] for name in GAIN_NAMES}


def best_yaml(campaign: Campaign, overrides: Mapping[str, Any], comment: str) -> str:
    """An ac_controller params file: the campaign's controller with the best gains."""
    controller = dict(campaign.scenario(0).get('ac_controller', {}))
    controller.update({k: (list(v) if isinstance(v, (list, tuple)) else v)
                       for k, v in overrides.items()})  # fmt: skip
    doc = {'ac_controller': {'ros__parameters': controller}}
    head = ''.join(f'# {line}\n' for line in comment.splitlines())
    return head + yaml.safe_dump(doc, sort_keys=False, default_flow_style=None)


def certify_gains(campaign, overrides, seed, count, evaluate) -> Dict[str, Any]:
    """Certificate and score of gains on fresh scenarios (indices 1 … count of `seed`)."""
    scenarios = with_gains(campaign.scenarios_of(range(1, count + 1), seed), overrides)
    result = evaluate(ScenarioTable.build(scenarios))
    done = np.ones(len(result), dtype=bool)
    return {'certificate': certificate(result, done),
            'score': score_batch(result, campaign.tune).to_dict()}  # fmt: skip


def _gain_text(gains: Mapping[str, Any]) -> str:
    def fmt(v):
        return (
            '(' + ', '.join(f'{x:.4g}' for x in v) + ')'
            if isinstance(v, (list, tuple))
            else f'{v:.4g}'
        )

    return ', '.join(f'{k} {fmt(v)}' for k, v in gains.items())


def report_text(summary: Mapping[str, Any]) -> str:
    tune = summary['tune']
    lines = [
        f"# ac_tune: {summary['campaign']}",
        '',
        f"Objective: the {tune['objective']} of the margin 1 − max|e|/ϑ over "
        f"{summary['scenarios_per_trial']} training scenarios, subject to max|u| ≤ "
        f"{tune['max_abs_u']} N·m and TV(u) ≤ {tune['tv_u']} N·m/s; {summary['trials']} trials "
        f"each; {summary['wall_s']:.0f} s wall.",
        '',
        f"Certified on {summary['certify_scenarios']} fresh scenarios (seed "
        f"{summary['certify_seed']}):",
        '',
        '| gains | training score | fresh: held | fresh: P(leave) ≤ (95 %) | worst margin | '
        'margin statistic | within limits |',
        '| --- | --- | --- | --- | --- | --- | --- |',
    ]
    for row in summary['compared']:
        cert, score = row['fresh']['certificate'], row['fresh']['score']
        training = row.get('training_score')
        lines.append(
            f"| {row['name']}: {_gain_text(row['gains'])} | "
            f"{'–' if training is None else f'{training:.4f}'} | "
            f"{cert['held']} of {cert['scenarios_run']} | "
            f"{cert['failure_probability_upper_bound']:.3g} | {cert['worst_margin']:.4f} | "
            f"{score['margin_statistic']:.4f} | {'yes' if score['feasible'] else 'no'} |"
        )
    best = summary['compared'][1]
    lines += ['', f"best.yaml holds the {best['name']} gains: "
              f"{held_sentence(best['fresh']['certificate'])}."]  # fmt: skip
    return '\n'.join(lines) + '\n'


def write_history_figure(out: Path, studies: Mapping[str, Any]) -> None:
    """search_history.png/svg: each study's objective per trial and its best so far (Optuna's)."""
    import warnings

    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    from matplotlib.figure import Figure
    from optuna.visualization.matplotlib import plot_optimization_history

    with warnings.catch_warnings():  # the matplotlib backend is marked experimental
        warnings.simplefilter('ignore')
        ax = plot_optimization_history(list(studies.values()))
    ax.set_ylabel('objective (−1 − excess: over the limits)', fontsize=8)
    ax.legend(fontsize=7, loc='lower right')
    figure = ax.get_figure()
    assert isinstance(figure, Figure)  # optuna draws on a figure of its own
    figure.set_size_inches(7, 4)
    figure.tight_layout()
    for ext in ('png', 'svg'):
        figure.savefig(out / f'search_history.{ext}', dpi=120)
    plt.close(figure)


def tune(args) -> int:
    campaign = load_campaign(args.campaign)
    spec = campaign.tune
    if not spec.gains:
        raise CampaignError(f'{args.campaign}: has no tune section with gains')
    seed = campaign.seed if args.seed is None else args.seed
    count = args.scenarios_per_trial or spec.scenarios_per_trial
    out = args.out or Path('bags') / 'tune' / args.campaign.stem
    prepare_out(out, args.overwrite)
    url = storage_url(args.storage, out)
    name = args.study_name or args.campaign.stem
    training = campaign.scenarios_of(range(count), seed)
    t0 = time.monotonic()
    # Both studies first: a storage that cannot be opened fails before any work starts.
    opened = {kind: open_study(url, f'{name}-{kind}', kind, seed)
              for kind in (spec.sampler, 'random')}  # fmt: skip
    certify_seed = seed + 1  # fresh scenarios: another generator than the training set's
    with make_engine(args.scheduler, args.workers, args.in_process) as engine:
        evaluate = Evaluator(engine)
        studies = run_studies(args.trials, opened, search_space(spec), evaluate, training, spec)
        compared = compare_gains(campaign, studies, training, evaluate)
        for row in compared:
            row['fresh'] = certify_gains(campaign, row['overrides'], certify_seed,
                                         args.certify_scenarios, evaluate)  # fmt: skip
    summary = {
        'campaign': str(args.campaign),
        'trials': args.trials,
        'scenarios_per_trial': count,
        'seed': seed,
        'certify_seed': certify_seed,
        'certify_scenarios': args.certify_scenarios,
        'tune': {
            'objective': spec.objective
            if spec.objective == 'min'
            else f'{spec.quantile:g} quantile',
            'sampler': spec.sampler,
            'max_abs_u': spec.max_abs_u,
            'tv_u': spec.tv_u,
            'ranges': spec.gains,
        },  # fmt: skip
        'study_names': [f'{name}-{kind}' for kind in studies],
        'wall_s': time.monotonic() - t0,
        'compared': [{k: v for k, v in row.items() if k != 'overrides'} for row in compared],
    }
    write_tuning(args, campaign, out, studies, compared, summary)
    return 0


def run_studies(trials: int, opened, space, evaluate, training, spec) -> Dict[str, Any]:
    """Each opened study (the sampler's, then random search) run for `trials` trials."""
    from tqdm import tqdm

    def objective(point):
        return evaluate_gains(training, controller_overrides(point), spec, evaluate)

    studies = {}
    for kind, study in opened.items():
        with tqdm(total=trials, desc=f'ac_tune {kind}', unit='trial', file=sys.stderr) as bar:
            studies[kind] = run_study(study, trials, space, objective, bar.update)
    return studies


def compare_gains(campaign, studies, training, evaluate) -> List[Dict[str, Any]]:
    """The campaign's (the paper's) gains, then each study's best, with training scores."""
    compared: List[Dict[str, Any]] = [
        {'name': 'campaign (paper)', 'gains': paper_gains(campaign),
         'training_score': None, 'overrides': {}}]  # fmt: skip
    for kind, study in studies.items():
        overrides = controller_overrides(study.best_trial.params)
        gains = dict(paper_gains(campaign), **overrides)
        compared.append({'name': f'{kind} best', 'gains': gains,
                         'training_score': float(study.best_value),
                         'overrides': overrides})  # fmt: skip
    zero = evaluate_gains(training, {}, campaign.tune, evaluate)
    compared[0]['training_score'] = None if zero is None else zero.score
    return compared


def write_tuning(args, campaign, out: Path, studies, compared, summary) -> None:
    """best.yaml, the search history figure, summary.json and report.md."""
    spec = campaign.tune
    (out / 'best.yaml').write_text(best_yaml(
        campaign, compared[1]['overrides'],
        f'ac_tune {args.campaign.name}: the {spec.sampler} search\'s best gains '
        f"(training score {compared[1]['training_score']:.4f}).\n"
        'Load it with: ac_controller --ros-args --params-file best.yaml',
    ))  # fmt: skip
    write_history_figure(out, studies)
    write_json(out / 'summary.json', summary)
    (out / 'report.md').write_text(
        report_text(summary) + '\n![search history](search_history.png)\n'
    )
    print(f'ac_tune: wrote {out} (best.yaml, summary.json, report.md, search_history.png)')


def main(argv: Optional[List[str]] = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    check_args(parser, args)
    args.out = args.out or Path('bags') / 'tune' / args.campaign.stem
    refusals = (CampaignError, OSError, ValueError)
    # The first SIGINT or SIGTERM stops the study and the Dask cluster (a KeyboardInterrupt
    # where they wait); a further one is only recorded: no traceback.
    with interruptible(raising=True):
        try:
            with nothing_left_on_refusal(args.out, refusals, files=('study.db',)):
                return tune(args)
        except KeyboardInterrupt:
            print(interrupted_line('ac_tune', kept_trials(args), 'no report'), file=sys.stderr)
            return EXIT_INTERRUPTED
        except refusals as exc:
            print(f'ac_tune: {_without_url(refusal_text(exc), args)}', file=sys.stderr)
            return 2


def kept_trials(args) -> str:
    """What an interrupted ac_tune kept: the finished trials, in the study's storage."""
    where = args.storage or os.environ.get(STORAGE_ENV) or 'study.db in the output directory'
    return f'the finished trials in {_without_url(where, args)}'


def _without_url(text: str, args) -> str:
    """An error message with the storage URL (which may hold a password) masked."""
    for url in (args.storage, os.environ.get(STORAGE_ENV)):
        text = masked(text, url)
    return text


if __name__ == '__main__':
    raise SystemExit(main())
