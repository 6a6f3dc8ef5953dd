"""Gain search: the widest certified margin within effort and smoothness limits (no ROS).

A trial sets the campaign's tunable gains (ξ per joint, κ, k1, k2, φ, within the ranges
of its `tune` section; never the bound) in every scenario of a fixed training batch,
runs the batch and scores it:

    score = statistic of 1 − max|e|/ϑ over the batch (its minimum, or a low quantile)

if every scenario keeps max |u_i| and TV(u_i) within the limits; otherwise the score is
−1 − (the largest relative excess), below any feasible one, so the optimiser learns the
limits too.  `Tuner` drives an Optuna study (TPE or CMA-ES) and, for comparison, a random
search of the same budget; optuna is imported only here.
"""

from __future__ import annotations

import importlib.util
import math
from dataclasses import dataclass
from typing import Any, Callable, Dict, List, Mapping, Optional, Sequence, Tuple
from urllib.parse import urlsplit

import numpy as np

from ac_batch.campaign import TuneSpec
from ac_batch.simulate import BatchResult
from ac_batch.table import Params, ScenarioError, ScenarioTable

INVALID_SCORE = -10.0  # gains the controller refuses (say, k2·dt ≥ 1)


class StorageError(ValueError):
    """The study storage cannot be used; the message holds neither its URL nor a password."""


def masked(text: str, url: Optional[str]) -> str:
    """`text` with the storage URL, and the password it may hold, replaced."""
    if not url:
        return text
    password = urlsplit(url).password
    text = text.replace(url, '<storage URL>')
    return text.replace(password, '***') if password else text


def search_space(spec: TuneSpec) -> Dict[str, Tuple[float, float, bool]]:
    """{dimension: (low, high, log)}: servo_gain becomes servo_gain_0 and servo_gain_1."""
    out = {}
    for name, (low, high) in spec.gains.items():
        log = name in spec.log
        if name == 'servo_gain':
            out['servo_gain_0'] = (low, high, log)
            out['servo_gain_1'] = (low, high, log)
        else:
            out[name] = (low, high, log)
    return out


def controller_overrides(point: Mapping[str, float]) -> Dict[str, Any]:
    """The ac_controller parameters of a point of the search space."""
    out: Dict[str, Any] = {}
    for name, value in point.items():
        if name.startswith('servo_gain_'):
            pair = out.setdefault('servo_gain', [None, None])
            pair[int(name[-1])] = float(value)
        else:
            out[name] = float(value)
    return out


def with_gains(
    scenarios: Sequence[Params], overrides: Mapping[str, Any]
) -> List[Dict[str, Dict[str, Any]]]:
    """Each scenario with the controller's gains replaced (the gains of a servo pair kept)."""
    out = []
    for params in scenarios:
        new = {node: dict(values) for node, values in params.items()}
        controller = new.setdefault('ac_controller', {})
        for name, value in overrides.items():
            if name == 'servo_gain':
                base = list(controller.get('servo_gain', (5.0, 5.0)))
                value = [base[j] if v is None else v for j, v in enumerate(value)]
            controller[name] = value
        out.append(new)
    return out


@dataclass(frozen=True)
class Score:
    """A batch's score and what it is made of."""

    score: float
    statistic: float  # the margin statistic
    worst_margin: float
    held: int
    scenarios: int
    excess: float  # largest relative excess over a limit (0: within all)

    @property
    def feasible(self) -> bool:
        return self.excess <= 0.0

    def to_dict(self) -> Dict[str, Any]:
        return {
            'score': self.score,
            'margin_statistic': self.statistic,
            'worst_margin': self.worst_margin,
            'held': self.held,
            'scenarios': self.scenarios,
            'limit_excess': self.excess,
            'feasible': self.feasible,
        }


def score_batch(result: BatchResult, spec: TuneSpec) -> Score:
    """The objective of `spec` on a batch's figures (see the module docstring)."""
    margin = np.where(np.isfinite(result.margin), result.margin, -np.inf)
    if spec.objective == 'min':
        statistic = float(np.min(margin))
    else:
        statistic = float(np.quantile(margin, spec.quantile, method='lower'))
    excess = 0.0
    for limit, names in ((spec.max_abs_u, ('max_abs_u_1', 'max_abs_u_2')),
                         (spec.tv_u, ('tv_u_1', 'tv_u_2'))):  # fmt: skip
        if limit is None:
            continue
        for j, name in enumerate(names):
            worst = float(np.nanmax(result.column(name)))
            excess = max(excess, worst / limit[j] - 1.0 if math.isfinite(worst) else math.inf)
    score = statistic if excess <= 0.0 else -1.0 - min(excess, 1e6)
    if not math.isfinite(score):
        score = INVALID_SCORE
    return Score(score, statistic, float(np.min(margin)), int(np.count_nonzero(result.held)),
                 len(result), excess)  # fmt: skip


Evaluate = Callable[[ScenarioTable], BatchResult]


def evaluate_gains(
    scenarios: Sequence[Params], overrides: Mapping[str, Any], spec: TuneSpec,
    evaluate: Evaluate,
) -> Optional[Score]:  # fmt: skip
    """The score of `overrides` on `scenarios`; None when the controller refuses the gains."""
    try:
        table = ScenarioTable.build(with_gains(scenarios, overrides))
    except ScenarioError:
        return None
    return score_batch(evaluate(table), spec)


def make_sampler(kind: str, seed: int):
    """An Optuna sampler: 'tpe', 'cmaes' (needs the cmaes package) or 'random'."""
    import optuna

    if kind == 'tpe':
        return optuna.samplers.TPESampler(seed=seed, n_startup_trials=10, multivariate=True)
    if kind == 'random':
        return optuna.samplers.RandomSampler(seed=seed)
    if kind == 'cmaes':
        # optuna's CmaEsSampler imports cmaes itself; say so here, before the first trial.
        if importlib.util.find_spec('cmaes') is None:
            raise ValueError('tune.sampler cmaes needs the cmaes package: pip install cmaes')
        return optuna.samplers.CmaEsSampler(seed=seed)
    raise ValueError(f'unknown sampler {kind!r}; known: tpe, cmaes, random')


def open_study(storage: str, study_name: str, sampler_kind: str, seed: int):
    """The study `study_name` in `storage` (created if new); StorageError without the URL."""
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    sampler = make_sampler(sampler_kind, seed)
    try:
        return optuna.create_study(
            storage=storage, study_name=study_name, direction='maximize', sampler=sampler,
            load_if_exists=True,
        )  # fmt: skip
    except Exception as exc:  # a driver's or the database's error: it may quote the URL
        raise StorageError(
            f'the study storage cannot be opened: {type(exc).__name__}: '
            f'{masked(str(exc).splitlines()[0] if str(exc) else "", storage)}'
        ) from None


def run_study(
    study, trials: int, space: Mapping[str, Tuple[float, float, bool]],
    objective: Callable[[Dict[str, float]], Optional[Score]],
    progress: Optional[Callable[[], None]] = None,
):  # fmt: skip
    """Run `trials` more trials of `study` (`open_study`) on `objective`; the study."""

    def optuna_objective(trial) -> float:
        point = {name: trial.suggest_float(name, lo, hi, log=log)
                 for name, (lo, hi, log) in space.items()}  # fmt: skip
        score = objective(point)
        if progress is not None:
            progress()
        if score is None:
            trial.set_user_attr('refused', True)
            return INVALID_SCORE
        for key, value in score.to_dict().items():
            trial.set_user_attr(key, value)
        return score.score

    study.optimize(optuna_objective, n_trials=trials, gc_after_trial=False)
    return study


def best_point(study) -> Dict[str, float]:
    return dict(study.best_trial.params)
