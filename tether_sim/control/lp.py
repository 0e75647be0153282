"""The LPs of the sequential linear programs (M1) and (P2), warm-started in HiGHS (no ROS).

Successive LPs of one SLP solve share their sparsity and differ little, so the optimal basis of one is a
near-optimal start for the next: :class:`WarmLP` keeps a HiGHS instance (highspy) and its last basis and
solves the next LP of the same size from it (on an mpc plan's LPs ~130 simplex iterations in place of
~5900 cold, without presolve, which a given basis skips).  With ``warm=False``, without highspy, or for an
LP of another size, the LP is solved cold by :func:`scipy.optimize.linprog` (the same HiGHS after its
presolve).  Either way the result is an optimum of the same LP, but a degenerate LP may return another
optimal vertex, and an SLP then follows another path.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy import sparse
from scipy.optimize import linprog

__all__ = ["LPResult", "WarmLP"]


@dataclass(frozen=True)
class LPResult:
    """What the SLPs read of an LP's solution: 0 = optimal (scipy's status codes), the primal x."""

    status: int
    x: np.ndarray


class WarmLP:
    """min c'x subject to A_ub x <= b_ub, A_eq x = b_eq, lo <= x <= hi, each solve started from the last basis."""

    def __init__(self, time_limit_s: float, warm: bool = True):
        self.time_limit_s = float(time_limit_s)
        self._basis: Any = None
        self._shape: tuple[int, int] | None = None
        self._highs: Any = None
        if not warm:  # scipy's HiGHS, cold, every time
            return
        try:
            import highspy
        except ImportError:
            return
        self._hs = highspy
        self._highs = highspy.Highs()
        self._highs.setOptionValue("output_flag", False)

    def solve(self, cost: np.ndarray, a_ub: sparse.spmatrix, b_ub: np.ndarray, a_eq: sparse.spmatrix,
              b_eq: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> LPResult:
        """The LP's optimum from the last basis (when the last LP had the same rows and columns)."""
        if self._highs is None:
            r = linprog(cost, A_ub=a_ub, b_ub=b_ub, A_eq=a_eq, b_eq=b_eq, bounds=np.column_stack([lo, hi]),
                        method="highs", options={"time_limit": self.time_limit_s})
            return LPResult(int(r.status), np.asarray(r.x) if r.x is not None else np.empty(0))
        hs = self._hs
        inf = hs.kHighsInf
        a = sparse.vstack([a_ub, a_eq]).tocsc()
        lp = hs.HighsLp()
        lp.num_col_, lp.num_row_ = cost.size, a.shape[0]
        lp.col_cost_ = cost
        lp.col_lower_ = np.where(np.isinf(lo), -inf, lo)
        lp.col_upper_ = np.where(np.isinf(hi), inf, hi)
        lp.row_lower_ = np.concatenate([np.full(b_ub.size, -inf), b_eq])
        lp.row_upper_ = np.concatenate([b_ub, b_eq])
        lp.a_matrix_.format_ = hs.MatrixFormat.kColwise
        lp.a_matrix_.start_ = a.indptr
        lp.a_matrix_.index_ = a.indices
        lp.a_matrix_.value_ = a.data
        h = self._highs
        h.passModel(lp)
        warm = self._basis is not None and self._shape == a.shape
        # HiGHS's time limit counts the instance's whole run time, not this run's: each LP gets its own
        h.setOptionValue("time_limit", h.getRunTime() + self.time_limit_s)
        h.setOptionValue("presolve", "off" if warm else "choose")
        if warm:
            h.setBasis(self._basis)
        h.run()
        if h.getModelStatus() != hs.HighsModelStatus.kOptimal:
            self._basis = None
            return LPResult(2, np.empty(0))
        self._basis, self._shape = h.getBasis(), a.shape
        return LPResult(0, np.asarray(h.getSolution().col_value))
