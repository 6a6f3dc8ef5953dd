"""Experiment files (config/experiments/*.yaml): runs, claims and figures (no ROS import).

An experiment names its runs; each run is the base params file with per-node parameter
overrides.  `include` composes experiments (the `paper` experiment includes the three
figure sets).  Every parameter is checked against the nodes' own specs before anything
starts, so a typo fails at once with the parameter's name, not after minutes of running.
A `sweep` (config/experiments/robustness.yaml) names controllers, a baseline and plant effects
at levels, one run each; the report then judges the bound level by level.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, List, Mapping, Optional, Set, Tuple

import yaml

from ac_common.parameter_spec import (
    ParameterValueError,
    check_value,
    is_ros_parameter,
    node_parameters,
    resolve,
)
from ac_common.params_file import params_file_problem
from ac_common.paths import share_path
from ac_controller.parameters import CONTROLLER_SPECS, build_law, check_adaptation_step
from ac_sim.parameters import SIM_SPECS, build_options, build_plant
from ac_trajectory.parameters import TRAJECTORY_SPECS, build_trajectory

NODE_SPECS = {
    'ac_sim': SIM_SPECS,
    'ac_trajectory': TRAJECTORY_SPECS,
    'ac_controller': CONTROLLER_SPECS,
}
# What each node builds from its values at start-up; a run checks the same before it starts.
NODE_BUILDERS = {
    'ac_sim': lambda v: (build_plant(v), build_options(v)),
    'ac_trajectory': build_trajectory,
    'ac_controller': build_law,
}
# Parameters rclpy itself declares; a params file may set them (and qos_overrides.*).
ROS_PARAMETERS = {'use_sim_time', 'start_type_description_service'}
DURATION_SPEC = next(s for s in SIM_SPECS if s.name == 'duration')


def node_values(values: Mapping[str, Any]) -> Dict[str, Any]:
    """A node's own parameters: without those rclpy declares (use_sim_time, qos_overrides.*)."""
    return {k: v for k, v in values.items() if not is_ros_parameter(k)}


class ExperimentError(ValueError):
    """An experiment file that cannot be run; the message says where and why."""


@dataclass(frozen=True)
class Run:
    """One closed-loop run: id (unique in the experiment), label and full node parameters."""

    run_id: str
    label: str
    experiment: str
    parameters: Dict[str, Dict[str, Any]]  # node name → ros__parameters

    def params_yaml(self) -> str:
        return yaml.safe_dump(
            {node: {'ros__parameters': values} for node, values in self.parameters.items()},
            sort_keys=False,
        )

    def controller_parameters(self) -> Dict[str, Any]:
        return dict(self.parameters.get('ac_controller', {}))


@dataclass(frozen=True)
class Effect:
    """One plant effect of a sweep: its levels in increasing strength, (run suffix, label)."""

    name: str
    title: str
    levels: Tuple[Tuple[str, str], ...]


@dataclass(frozen=True)
class Sweep:
    """Controllers × (baseline + each effect's levels); run `<controller>/<level>` of each.

    `guaranteed` is the controller whose guarantee the report judges, `fallback` the law
    its safety layer hands control to near the bound (both among `controllers`).
    """

    controllers: Tuple[Tuple[str, str], ...]  # (run prefix, label)
    baseline: Tuple[str, str]  # (run suffix, label): the plant without any effect
    effects: Tuple[Effect, ...]
    guaranteed: str
    fallback: Optional[str] = None

    def run_name(self, controller: str, level: str) -> str:
        return f'{controller}/{level}'

    def label(self, controller: str) -> str:
        return dict(self.controllers)[controller]

    def effect_levels(self, effect: Effect) -> Tuple[Tuple[str, str], ...]:
        """The baseline, then the effect's levels: the x axis of the effect's figure."""
        return (self.baseline,) + effect.levels


@dataclass
class Experiment:
    """Runs, claims and figures; those of included experiments come along, prefixed."""

    name: str
    description: str
    runs: List[Run] = field(default_factory=list)
    claims: List[Dict[str, Any]] = field(default_factory=list)
    figures: List[Dict[str, Any]] = field(default_factory=list)
    sections: List['Experiment'] = field(default_factory=list)
    sweep: Optional[Sweep] = None  # a robustness sweep over plant effects, if the file has one


def experiments_dir() -> Path:
    """config/experiments of the checkout or of the installed package."""
    return share_path('config', 'experiments')


def available() -> List[str]:
    return sorted(p.stem for p in experiments_dir().glob('*.yaml'))


def load_experiment(
    name_or_path: str, *, _stack: Optional[List[str]] = None, _directory: Optional[Path] = None
) -> Experiment:
    """Load and check an experiment by name (config/experiments/<name>.yaml) or path.

    Included names are looked up beside the including file.
    """
    path = Path(name_or_path)
    if not path.suffix:
        path = (_directory or experiments_dir()) / f'{name_or_path}.yaml'
    if not path.is_file():
        if path.suffix or path.exists():
            raise ExperimentError(
                f'experiment file {path}: {"not a file" if path.exists() else "no such file"}'
            )
        raise ExperimentError(f'no experiment {name_or_path!r}; known: {", ".join(available())}')
    name = path.stem
    stack = (_stack or []) + [name]
    if name in (_stack or []):
        raise ExperimentError(f'experiment includes itself: {" → ".join(stack)}')
    doc = _read_experiment(path)
    _check_keys(path, doc)
    exp = Experiment(name, str(doc.get('description', name)))
    for included in doc.get('include') or []:
        section = load_experiment(str(included), _stack=stack, _directory=path.parent)
        exp.sections.append(section)
        exp.runs += section.runs
    if doc.get('runs'):
        section = _own_section(path, name, exp.description, doc)
        exp.sections.append(section)
        exp.runs += section.runs
    if not exp.runs:
        raise ExperimentError(f'{path}: no runs and nothing included')
    return exp


EXPERIMENT_KEYS = ('description', 'params_file', 'runs', 'claims', 'figures', 'include', 'sweep')


def _check_keys(path: Path, doc: Dict[str, Any]) -> None:
    unknown = set(doc) - set(EXPERIMENT_KEYS)
    if unknown:
        raise ExperimentError(f'{path}: unknown keys {sorted(unknown)}')
    for key in ('include', 'runs', 'claims', 'figures'):
        if not isinstance(doc.get(key) or [], list):
            raise ExperimentError(
                f'{path}: {key!r} must be a list, got {type(doc[key]).__name__} {doc[key]!r}'
            )


def _own_section(path: Path, name: str, description: str, doc: Dict[str, Any]) -> Experiment:
    """The file's own runs, claims, figures and sweep (beside what it includes)."""
    base = _base_parameters(path, doc.get('params_file'))
    section = Experiment(name, description)
    for i, entry in enumerate(doc['runs']):
        section.runs.append(_run(path, name, base, entry, i))
    ids = [r.run_id for r in section.runs]
    if len(set(ids)) != len(ids):
        raise ExperimentError(f'{path}: run names repeat: {ids}')
    labels = {r.run_id.split('/', 1)[1] for r in section.runs}
    section.claims = [_claim(path, c, labels) for c in doc.get('claims') or []]
    section.figures = list(doc.get('figures') or [])
    for fig in section.figures:
        _check_figure(path, fig, labels)
    if doc.get('sweep') is not None:
        section.sweep = _sweep(path, doc['sweep'], labels)
        section.figures += sweep_figures(section.sweep)
    files = [fig['file'] for fig in section.figures]
    if len(set(files)) != len(files):
        raise ExperimentError(f'{path}: figure files repeat: {files}')
    return section


def _check_figure(path: Path, fig: Any, labels: Set[str]) -> None:
    if not isinstance(fig, dict) or not isinstance(fig.get('runs', []), list):
        raise ExperimentError(f'{path}: figure {fig!r}: needs kind, runs (a list) and file')
    missing = [r for r in fig.get('runs', []) if r not in labels]
    if missing or fig.get('kind') not in ('comparison', 'assumption_w') or not fig.get('file'):
        raise ExperimentError(
            f'{path}: figure {fig!r}: needs kind comparison|assumption_w, a file '
            f'and known runs (unknown: {missing})'
        )


def _read_experiment(path: Path) -> Dict[str, Any]:
    """The experiment file's top-level mapping, or ExperimentError in one line."""
    try:
        doc = yaml.safe_load(path.read_text(encoding='utf-8'))
    except (OSError, UnicodeDecodeError) as exc:
        raise ExperimentError(
            f'experiment file {path}: cannot be read ({getattr(exc, "strerror", None) or exc})'
        ) from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, 'problem_mark', None)
        where = f' at line {mark.line + 1}, column {mark.column + 1}' if mark is not None else ''
        problem = getattr(exc, 'problem', None) or str(exc).splitlines()[0]
        raise ExperimentError(
            f'experiment file {path}: malformed YAML ({problem}{where})'
        ) from None
    if doc is None:
        return {}
    if not isinstance(doc, dict):
        raise ExperimentError(
            f'experiment file {path}: the top level is a {type(doc).__name__}, not a mapping '
            f'of description, params_file, runs, claims, figures, include'
        )
    return doc


def read_params_file(params_file: Path) -> Dict[str, Dict[str, Any]]:
    """{node: ros__parameters} for the three nodes from a ROS 2 params file.

    '/**' applies to each.
    ExperimentError, naming the file, for a missing, malformed or misshapen file (the
    same checks a node makes before rclpy reads it) and for a section of an unknown node.
    """
    problem = params_file_problem(str(params_file))
    if problem is not None:
        raise ExperimentError(problem)
    data = yaml.safe_load(Path(params_file).read_text(encoding='utf-8')) or {}
    unknown = [key for key in data if key != '/**' and str(key).lstrip('/') not in NODE_SPECS]
    if unknown:
        raise ExperimentError(
            f'params file {params_file}: unknown node {unknown[0]!r}; known: '
            f'{", ".join(NODE_SPECS)} (and /** for all)'
        )
    try:
        return {node: node_parameters(data, node) for node in NODE_SPECS}
    except ValueError as exc:
        raise ExperimentError(f'params file {params_file}: {exc}') from None


def _base_parameters(path: Path, params_file: Optional[str]) -> Dict[str, Dict[str, Any]]:
    if params_file is None:
        return {}
    if not isinstance(params_file, str):
        raise ExperimentError(f'{path}: params_file must be a file name, got {params_file!r}')
    try:
        return read_params_file((path.parent / params_file).resolve())
    except ExperimentError as exc:
        raise ExperimentError(f'{path}: {exc}') from None


def _run(
    path: Path, experiment: str, base: Mapping[str, Dict[str, Any]], entry: Any, index: int
) -> Run:
    if not isinstance(entry, dict) or 'name' not in entry:
        raise ExperimentError(f'{path}: run #{index + 1} needs a name')
    params = copy.deepcopy(dict(base))
    node_overrides = entry.get('parameters') or {}
    if not isinstance(node_overrides, dict):
        raise ExperimentError(
            f'{path}: run {entry["name"]!r}: parameters must map node names to parameters'
        )
    for node, overrides in node_overrides.items():
        if node not in NODE_SPECS:
            raise ExperimentError(
                f'{path}: run {entry["name"]!r}: unknown node {node!r}; '
                f'known: {", ".join(NODE_SPECS)}'
            )
        if not isinstance(overrides or {}, dict):
            raise ExperimentError(
                f'{path}: run {entry["name"]!r}, node {node}: expected a mapping of '
                f'parameter names to values, got {overrides!r}'
            )
        params.setdefault(node, {}).update(overrides or {})
    try:
        check_run_parameters(params)
    except ExperimentError as exc:
        raise ExperimentError(f'{path}: run {entry["name"]!r}: {exc}') from None
    run_id = f'{experiment}/{entry["name"]}'
    return Run(run_id, str(entry.get('label', entry['name'])), experiment, params)


def check_run_parameters(params: Mapping[str, Mapping[str, Any]]) -> None:
    """Everything a run's nodes would refuse at start-up, checked before anything starts.

    Each node's values are resolved against its specs and built into what the node builds
    (an unknown name, a bad value or an inconsistent set is refused); then the rules only
    the whole run knows: ϑ0 > |e(0)| (`check_initial_error`) and k2·dt < 1 for the
    plant's dt (`check_adaptation_step`).  ExperimentError names the node and parameter.
    """
    values: Dict[str, Dict[str, Any]] = {}
    for node, specs in NODE_SPECS.items():
        try:
            values[node] = resolve(specs, node_values(params.get(node, {})))
            NODE_BUILDERS[node](values[node])
        except ValueError as exc:  # ParameterValueError, or a builder's own check
            raise ExperimentError(f'node {node}: {exc}') from None
    check_initial_error(params)
    try:
        check_adaptation_step(values['ac_controller'], values['ac_sim']['dt'])
    except ParameterValueError as exc:
        raise ExperimentError(str(exc)) from None


def check_duration(duration: float) -> float:
    """A --duration override checked like the plant's `duration` parameter."""
    try:
        return check_value(DURATION_SPEC, duration)
    except ParameterValueError as exc:
        raise ExperimentError(f'--duration {duration:g}: {exc} simulated seconds') from None


def with_duration(
    params: Mapping[str, Mapping[str, Any]], duration: Optional[float]
) -> Dict[str, Dict[str, Any]]:
    """A copy of a run's parameters with the plant's duration overridden (None: unchanged)."""
    out = {node: dict(values) for node, values in params.items()}
    if duration is not None:
        out.setdefault('ac_sim', {})['duration'] = duration
    return out


def check_initial_error(params: Mapping[str, Mapping[str, Any]]) -> None:
    """ϑ0 must exceed |e(0)| = |q(0) − P(0)|, or the DDCP (Eq. 9) is broken before the start.

    Only the whole graph knows both sides (the plant's q(0), the trajectory's P(0), the
    controller's ϑ0), so this is checked where a run is put together.
    """
    sim = resolve(SIM_SPECS, node_values(params.get('ac_sim', {})))
    trajectory = build_trajectory(
        resolve(TRAJECTORY_SPECS, node_values(params.get('ac_trajectory', {})))
    )
    controller = resolve(CONTROLLER_SPECS, node_values(params.get('ac_controller', {})))
    reference = trajectory.sample(0.0).position
    for i in range(2):
        error_deg = abs(sim['initial_position_deg'][i] - math.degrees(reference[i]))
        if error_deg >= controller['bound_initial_deg'][i]:
            raise ExperimentError(
                f"parameter 'bound_initial_deg'[{i}] = {controller['bound_initial_deg'][i]!r} "
                f'must exceed |q(0) − P(0)| = {error_deg:.6g}° of joint {i + 1}: '
                'the bound is left before the start'
            )


CLAIM_FIELDS = {
    'inside_bound': {'runs'},
    'leaves_bound': {'runs'},
    'chatters_more': {'run', 'than', 'factor'},
    'w_above': {'run', 'level'},
}


def _claim(path: Path, claim: Any, run_names: set) -> Dict[str, Any]:
    check = claim.get('check') if isinstance(claim, dict) else None
    if check not in CLAIM_FIELDS:
        raise ExperimentError(
            f'{path}: claim {claim!r}: check must be one of {sorted(CLAIM_FIELDS)}'
        )
    missing = CLAIM_FIELDS[check] - set(claim)
    if missing:
        raise ExperimentError(f'{path}: claim {check}: needs {sorted(missing)}')
    named = list(claim.get('runs', [])) + [claim[k] for k in ('run', 'than') if k in claim]
    unknown = [r for r in named if r not in run_names]
    if unknown:
        raise ExperimentError(f'{path}: claim {check}: unknown runs {unknown}')
    return dict(claim)


FALLBACK_FIGURE = 'fallback'  # the guaranteed law against its fall-back where the bound broke


def _pairs(path: Path, what: str, value: Any) -> Tuple[Tuple[str, str], ...]:
    """A mapping of names to labels, in file order, as (name, label) pairs."""
    if not isinstance(value, dict) or not value:
        raise ExperimentError(f'{path}: sweep {what} must map names to labels, got {value!r}')
    return tuple((str(k), str(v)) for k, v in value.items())


def _sweep(path: Path, doc: Any, run_names: set) -> Sweep:
    """The file's `sweep`, with every run it names present among the file's runs."""
    if not isinstance(doc, dict):
        raise ExperimentError(f'{path}: sweep must be a mapping, got {doc!r}')
    unknown = set(doc) - {'controllers', 'baseline', 'effects', 'guaranteed', 'fallback'}
    if unknown:
        raise ExperimentError(f'{path}: sweep: unknown keys {sorted(unknown)}')
    controllers = _pairs(path, 'controllers', doc.get('controllers'))
    baseline = _pairs(path, 'baseline', doc.get('baseline'))
    if len(baseline) != 1:
        raise ExperimentError(f'{path}: sweep baseline must be one run name: label')
    effects = []
    for entry in doc.get('effects') or []:
        if not isinstance(entry, dict) or not entry.get('name'):
            raise ExperimentError(f'{path}: sweep effect {entry!r}: needs a name and levels')
        levels = _pairs(path, f'effect {entry["name"]!r} levels', entry.get('levels'))
        effects.append(Effect(str(entry['name']), str(entry.get('title', entry['name'])), levels))
    if not effects:
        raise ExperimentError(f'{path}: sweep needs effects, each with levels')
    names = [e.name for e in effects]
    if len(set(names)) != len(names) or FALLBACK_FIGURE in names:
        raise ExperimentError(
            f'{path}: sweep effect names must be distinct and not {FALLBACK_FIGURE!r}: {names}'
        )
    keys = [c for c, _ in controllers]
    for role in ('guaranteed', 'fallback'):
        if doc.get(role) is not None and doc[role] not in keys:
            raise ExperimentError(
                f'{path}: sweep {role} {doc[role]!r} is not one of the controllers {keys}'
            )
    if doc.get('guaranteed') is None:
        raise ExperimentError(f'{path}: sweep needs guaranteed: the controller judged')
    sweep = Sweep(controllers, baseline[0], tuple(effects), doc['guaranteed'], doc.get('fallback'))
    missing = sorted(
        {
            sweep.run_name(c, level)
            for c in keys
            for e in effects
            for level, _ in sweep.effect_levels(e)
        }
        - run_names
    )
    if missing:
        raise ExperimentError(f'{path}: sweep names runs the file does not have: {missing}')
    return sweep


def sweep_figures(sweep: Sweep) -> List[Dict[str, Any]]:
    """One figure per effect (bound ratio against level), and the fall-back figure.

    Each is a PNG with an SVG of the same name beside it, as the other figures are.
    """
    figures: List[Dict[str, Any]] = [
        {'kind': 'sweep', 'effect': e.name, 'file': f'{e.name}.png', 'title': e.title}
        for e in sweep.effects
    ]
    if sweep.fallback is not None:
        figures.append({'kind': 'sweep_fallback', 'file': f'{FALLBACK_FIGURE}.png'})
    return figures
