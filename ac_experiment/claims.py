"""The paper's claims as checks on measured metrics, each with PASS/FAIL and the number.

Pure functions of the analysis entries (`ac_analyze`'s JSON per bag), so they are tested
on synthetic metrics that must pass and must fail.  A claim that does not reproduce is
reported as FAIL with what was measured, never hidden.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, Dict, List, Mapping, Optional

Metrics = Mapping[str, Any]  # one analysis entry: {'joints': [...], 'assumption_w': {...}, ...}


@dataclass(frozen=True)
class ClaimResult:
    check: str
    paper: str
    passed: bool
    measured: str


def max_ratio(m: Metrics) -> Optional[float]:
    ratios = [j['max_bound_ratio'] for j in m['joints']]
    return None if any(r is None for r in ratios) else max(ratios)


def _complete(m: Metrics) -> bool:
    """No state step missing from the run (a truncated run proves nothing about the bound)."""
    return not (m.get('missing') or {}).get('state_steps')


def _ratio_text(name: str, m: Metrics) -> str:
    parts = []
    for j in m['joints']:
        r, cross = j['max_bound_ratio'], j['first_bound_crossing_s']
        text = 'n/a' if r is None else f'{r:.3f}'
        if cross is not None:
            text += f' (left at {cross:.2f} s)'
        parts.append(f"{j['joint'].replace('_joint', '')} {text}")
    return f'{name}: max |e|/ϑ ' + ', '.join(parts)


def inside_bound(claim: Mapping[str, Any], runs: Mapping[str, Metrics]) -> ClaimResult:
    """Every |e_i|/ϑ_i < 1 over the whole run, for every named run (the DDCP, Eq. 9)."""
    ok = all(
        _complete(runs[r]) and (ratio := max_ratio(runs[r])) is not None and ratio < 1.0
        for r in claim['runs']
    )
    return ClaimResult(
        'inside_bound',
        claim.get('paper', ''),
        ok,
        '; '.join(_ratio_text(r, runs[r]) for r in claim['runs']),
    )


def leaves_bound(claim: Mapping[str, Any], runs: Mapping[str, Metrics]) -> ClaimResult:
    """Some |e_i| reaches ϑ_i in every named run."""
    ok = all((ratio := max_ratio(runs[r])) is not None and ratio >= 1.0 for r in claim['runs'])
    return ClaimResult(
        'leaves_bound',
        claim.get('paper', ''),
        ok,
        '; '.join(_ratio_text(r, runs[r]) for r in claim['runs']),
    )


def _total_variation(m: Metrics) -> Optional[float]:
    values = [j['chattering_Nm_per_s'] for j in m['joints']]
    return None if any(v is None for v in values) else sum(values)


def chatters_more(claim: Mapping[str, Any], runs: Mapping[str, Metrics]) -> ClaimResult:
    """The run's input total variation per second is ≥ factor × the other run's."""
    tv, ref = _total_variation(runs[claim['run']]), _total_variation(runs[claim['than']])
    if tv is None or ref is None:
        return ClaimResult('chatters_more', claim.get('paper', ''), False, 'no inputs recorded')
    ratio = tv / ref if ref > 0 else float('inf')
    return ClaimResult(
        'chatters_more',
        claim.get('paper', ''),
        ratio >= float(claim['factor']),
        f"TV(u) {claim['run']} {tv:.4g} N·m/s vs {claim['than']} {ref:.4g} N·m/s: "
        f"{ratio:.1f}× (needs ≥ {claim['factor']}×)",
    )


def w_above(claim: Mapping[str, Any], runs: Mapping[str, Metrics]) -> ClaimResult:
    """`min` over the run of Assumption 1's W (Eq. 26) is above the level."""
    w = runs[claim['run']].get('assumption_w')
    if w is None:
        return ClaimResult(
            'w_above', claim.get('paper', ''), False, 'W unavailable (no /ac/plant_truth)'
        )
    return ClaimResult(
        'w_above',
        claim.get('paper', ''),
        w['min'] > float(claim['level']),
        f"{claim['run']}: W in [{w['min']:.4g}, {w['max']:.4g}], lowest at "
        f"{w['time_of_min_s']:.2f} s (needs > {claim['level']})",
    )


CHECKS: Dict[str, Callable[[Mapping[str, Any], Mapping[str, Metrics]], ClaimResult]] = {
    'inside_bound': inside_bound,
    'leaves_bound': leaves_bound,
    'chatters_more': chatters_more,
    'w_above': w_above,
}


def evaluate(claims: List[Mapping[str, Any]], runs: Mapping[str, Metrics]) -> List[ClaimResult]:
    return [CHECKS[c['check']](c, runs) for c in claims]
