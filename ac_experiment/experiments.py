"""Experiment files (config/experiments/*.yaml): runs, claims and figures (no ROS import).

An experiment names its runs; each run is the base params file with per-node parameter
overrides.  `include` composes experiments (the `paper` experiment includes the three
figure sets).  Every parameter is checked against the nodes' own specs before anything
starts, so a typo fails at once with the parameter's name, not after minutes of running.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, List, Mapping, Optional

import yaml

from ac_common.parameter_spec import ParameterValueError, resolve
from ac_common.paths import share_path
from ac_controller.parameters import CONTROLLER_SPECS
from ac_sim.parameters import SIM_SPECS
from ac_trajectory.parameters import TRAJECTORY_SPECS, build_trajectory

NODE_SPECS = {'ac_sim': SIM_SPECS, 'ac_trajectory': TRAJECTORY_SPECS, 'ac_controller': CONTROLLER_SPECS}
# Parameters rclpy itself declares; a params file may set them.
ROS_PARAMETERS = {'use_sim_time'}


def node_values(values: Mapping[str, Any]) -> Dict[str, Any]:
    """A node's own parameters: without those rclpy declares (use_sim_time, qos_overrides.*)."""
    return {k: v for k, v in values.items() if k not in ROS_PARAMETERS and not k.startswith('qos_overrides.')}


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
        return yaml.safe_dump({node: {'ros__parameters': values} for node, values in self.parameters.items()},
                              sort_keys=False)

    def controller_parameters(self) -> Dict[str, Any]:
        return dict(self.parameters.get('ac_controller', {}))


@dataclass
class Experiment:
    """Runs, claims and figures; those of included experiments come along, prefixed."""

    name: str
    description: str
    runs: List[Run] = field(default_factory=list)
    claims: List[Dict[str, Any]] = field(default_factory=list)
    figures: List[Dict[str, Any]] = field(default_factory=list)
    sections: List['Experiment'] = field(default_factory=list)


def experiments_dir() -> Path:
    """config/experiments of the checkout or of the installed package."""
    return share_path('config', 'experiments')


def available() -> List[str]:
    return sorted(p.stem for p in experiments_dir().glob('*.yaml'))


def load_experiment(name_or_path: str, *, _stack: Optional[List[str]] = None,
                    _directory: Optional[Path] = None) -> Experiment:
    """Load and check an experiment by name (config/experiments/<name>.yaml) or path.

    Included names are looked up beside the including file.
    """
    path = Path(name_or_path)
    if not path.suffix:
        path = (_directory or experiments_dir()) / f'{name_or_path}.yaml'
    if not path.is_file():
        raise ExperimentError(f'no experiment {name_or_path!r}; known: {", ".join(available())}')
    name = path.stem
    stack = (_stack or []) + [name]
    if name in (_stack or []):
        raise ExperimentError(f'experiment includes itself: {" → ".join(stack)}')
    try:
        doc = yaml.safe_load(path.read_text()) or {}
    except yaml.YAMLError as exc:
        raise ExperimentError(f'{path}: not valid YAML: {exc}') from None
    if not isinstance(doc, dict):
        raise ExperimentError(f'{path}: expected a mapping at the top level')
    unknown = set(doc) - {'description', 'params_file', 'runs', 'claims', 'figures', 'include'}
    if unknown:
        raise ExperimentError(f'{path}: unknown keys {sorted(unknown)}')
    exp = Experiment(name, str(doc.get('description', name)))
    for included in doc.get('include') or []:
        section = load_experiment(str(included), _stack=stack, _directory=path.parent)
        exp.sections.append(section)
        exp.runs += section.runs
    if doc.get('runs'):
        base = _base_parameters(path, doc.get('params_file'))
        section = Experiment(name, exp.description)
        for i, entry in enumerate(doc['runs']):
            section.runs.append(_run(path, name, base, entry, i))
        ids = [r.run_id for r in section.runs]
        if len(set(ids)) != len(ids):
            raise ExperimentError(f'{path}: run names repeat: {ids}')
        section.claims = [_claim(path, c, set(r.run_id.split('/', 1)[1] for r in section.runs))
                          for c in doc.get('claims') or []]
        section.figures = list(doc.get('figures') or [])
        for fig in section.figures:
            missing = [r for r in fig.get('runs', []) if r not in {x.run_id.split('/', 1)[1] for x in section.runs}]
            if missing or fig.get('kind') not in ('comparison', 'assumption_w') or not fig.get('file'):
                raise ExperimentError(f'{path}: figure {fig!r}: needs kind comparison|assumption_w, a file '
                                      f'and known runs (unknown: {missing})')
        exp.sections.append(section)
        exp.runs += section.runs
    if not exp.runs:
        raise ExperimentError(f'{path}: no runs and nothing included')
    return exp


def _base_parameters(path: Path, params_file: Optional[str]) -> Dict[str, Dict[str, Any]]:
    if params_file is None:
        return {}
    base_path = (path.parent / params_file).resolve()
    try:
        data = yaml.safe_load(base_path.read_text()) or {}
    except OSError as exc:
        raise ExperimentError(f'{path}: params_file {params_file!r}: {exc}') from None
    return {node: dict((section or {}).get('ros__parameters') or {}) for node, section in data.items()}


def _run(path: Path, experiment: str, base: Mapping[str, Dict[str, Any]], entry: Any, index: int) -> Run:
    if not isinstance(entry, dict) or 'name' not in entry:
        raise ExperimentError(f'{path}: run #{index + 1} needs a name')
    params = copy.deepcopy(dict(base))
    for node, overrides in (entry.get('parameters') or {}).items():
        if node not in NODE_SPECS:
            raise ExperimentError(f'{path}: run {entry["name"]!r}: unknown node {node!r}; '
                                  f'known: {", ".join(NODE_SPECS)}')
        params.setdefault(node, {}).update(overrides or {})
    for node, values in params.items():
        if node not in NODE_SPECS:
            raise ExperimentError(f'{path}: unknown node {node!r} in the params file')
        try:
            resolve(NODE_SPECS[node], node_values(values))
        except ParameterValueError as exc:
            raise ExperimentError(f'{path}: run {entry["name"]!r}, node {node}: {exc}') from None
    try:
        check_initial_error(params)
    except ExperimentError as exc:
        raise ExperimentError(f'{path}: run {entry["name"]!r}: {exc}') from None
    run_id = f'{experiment}/{entry["name"]}'
    return Run(run_id, str(entry.get('label', entry['name'])), experiment, params)


def check_initial_error(params: Mapping[str, Mapping[str, Any]]) -> None:
    """ϑ0 must exceed |e(0)| = |q(0) − P(0)|, or the DDCP (Eq. 9) is broken before the start.

    Only the whole graph knows both sides (the plant's q(0), the trajectory's P(0), the
    controller's ϑ0), so this is checked where a run is put together.
    """
    sim = resolve(SIM_SPECS, node_values(params.get('ac_sim', {})))
    trajectory = build_trajectory(resolve(TRAJECTORY_SPECS, node_values(params.get('ac_trajectory', {}))))
    controller = resolve(CONTROLLER_SPECS, node_values(params.get('ac_controller', {})))
    reference = trajectory.sample(0.0).position
    for i in range(2):
        error_deg = abs(sim['initial_position_deg'][i] - math.degrees(reference[i]))
        if error_deg >= controller['bound_initial_deg'][i]:
            raise ExperimentError(
                f"parameter 'bound_initial_deg'[{i}] = {controller['bound_initial_deg'][i]!r} must exceed "
                f'|q(0) − P(0)| = {error_deg:.6g}° of joint {i + 1}: the bound is left before the start')


CLAIM_FIELDS = {
    'inside_bound': {'runs'},
    'leaves_bound': {'runs'},
    'chatters_more': {'run', 'than', 'factor'},
    'w_above': {'run', 'level'},
}


def _claim(path: Path, claim: Any, run_names: set) -> Dict[str, Any]:
    check = claim.get('check') if isinstance(claim, dict) else None
    if check not in CLAIM_FIELDS:
        raise ExperimentError(f'{path}: claim {claim!r}: check must be one of {sorted(CLAIM_FIELDS)}')
    missing = CLAIM_FIELDS[check] - set(claim)
    if missing:
        raise ExperimentError(f'{path}: claim {check}: needs {sorted(missing)}')
    named = list(claim.get('runs', [])) + [claim[k] for k in ('run', 'than') if k in claim]
    unknown = [r for r in named if r not in run_names]
    if unknown:
        raise ExperimentError(f'{path}: claim {check}: unknown runs {unknown}')
    return dict(claim)
