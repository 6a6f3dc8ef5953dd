"""Run a scenario table: every scenario's figures, in parallel over scenarios (no ROS import).

`simulate` runs a `ScenarioTable` in one compiled call, its rows spread over numba's
threads (`batch_kernel`).  Each row is the node graph's lockstep run of that scenario,
so a row equals `ac_loop.closed_loop.run_closed_loop` with the node's `GuardedLaw`.
`BatchResult` holds the figures by column name (`RESULT_COLUMNS`) plus the derived
margin and whether the bound held.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Dict, Optional

import numba
import numpy as np

from ac_batch.compiled_batch import RESULT_COLUMNS, batch_kernel, empty_results
from ac_batch.table import ScenarioTable


@dataclass(frozen=True)
class BatchResult:
    """The figures of N scenarios, row i for scenario i (`RESULT_COLUMNS`)."""

    values: np.ndarray  # N × len(RESULT_COLUMNS)

    def __len__(self) -> int:
        return int(self.values.shape[0])

    def column(self, name: str) -> np.ndarray:
        return self.values[:, RESULT_COLUMNS.index(name)]

    @property
    def max_ratio(self) -> np.ndarray:
        """Max over t and joints of |e_i|/ϑ_i."""
        return np.maximum(self.column('max_ratio_1'), self.column('max_ratio_2'))

    @property
    def margin(self) -> np.ndarray:
        """1 − max |e|/ϑ: 1 on the reference, 0 on the bound, < 0 outside."""
        return 1.0 - self.max_ratio

    @property
    def held(self) -> np.ndarray:
        """Whether |e_i| < ϑ_i at every state and joint (a NaN run did not hold)."""
        return self.max_ratio < 1.0

    def columns(self) -> Dict[str, np.ndarray]:
        """Every figure by name, with `margin` and `held` added."""
        out = {name: self.values[:, j] for j, name in enumerate(RESULT_COLUMNS)}
        out['max_ratio'] = self.max_ratio
        out['margin'] = self.margin
        out['held'] = self.held
        return out

    @staticmethod
    def concat(parts) -> 'BatchResult':
        return BatchResult(np.concatenate([p.values for p in parts], axis=0))


def simulate(table: ScenarioTable, threads: Optional[int] = None) -> BatchResult:
    """Run every scenario of `table`, spread over `threads` numba threads (default: all).

    Parameters
    ----------
    table
        The scenarios (`ScenarioTable.build`).
    threads
        How many numba threads share the rows; None keeps numba's setting.

    Returns
    -------
    BatchResult
        One row per scenario, in the table's order.
    """
    out = empty_results(len(table))
    previous = numba.get_num_threads()
    if threads is not None:
        numba.set_num_threads(max(1, min(int(threads), numba.config.NUMBA_NUM_THREADS)))
    try:
        batch_kernel(
            table.kind, table.params, table.fallback_kind, table.fallback_params, table.guard,
            table.effort_limit, table.fallback_ratios, table.sim_effort_limit,
            table.profile_code, table.base, table.coefficients, table.friction,
            table.trajectory, table.bound, table.dt_ns, table.steps, table.state, table.alpha,
            out,
        )  # fmt: skip
    finally:
        numba.set_num_threads(previous)
    return BatchResult(out)
