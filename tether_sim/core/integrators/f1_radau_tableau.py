"""Gauss-Radau quadrature of the tether drag's moment F1(X) = int_0^1 u exp(X u) du (data, no code).

Weight u on [0, 1] with the node u = 1 fixed (its exponential is the subsatellite's density factor E itself, so
an n-node rule costs n - 1 exponential series): the n - 1 free nodes are the roots of the Jacobi polynomial
P_{n-1}^{(1,1)} (scipy.special.roots_jacobi(n - 1, 1, 1)) mapped to [0, 1]; the weights solve the moment
equations sum_i w_i u_i^k = 1 / (k + 2), k < n (in exact rational arithmetic from the float nodes), so the rule
is exact for polynomials of degree 2n - 2.  Rows: n = 3 .. 7.  X_LIMITS[n - 3] is the largest |X| where
sum_i w_i exp(u_i X) stays within 4e-16 relative of F1(X) (measured against its exact power series
sum_m X^m / (m! (m + 2)) on a grid of 1500 points, X of both signs, rounded down).
"""

from __future__ import annotations

import numpy as np

__all__ = ["NODES", "WEIGHTS", "W_END", "X_LIMITS"]

NODES = np.zeros((5, 6))
"""Row n - 3: the n - 1 free nodes in [0, 1] (zeros after them)."""
WEIGHTS = np.zeros((5, 6))
"""Row n - 3: the weights of the free nodes."""
W_END = np.array([0.08333333333333337, 0.05000000000000002, 0.03333333333333333, 0.023809523809523763,
                  0.01785714285714289])
"""The weight of the node u = 1 of each rule."""
for _i, (_u, _w) in enumerate((
        ((0.27639320225002106, 0.7236067977499789), (0.1151638342708421, 0.30150283239582454)),
        ((0.17267316464601146, 0.5, 0.8273268353539885), (0.0470054725980809, 0.17777777777777776,
                                                         0.22521674962414134)),
        ((0.11747233803526769, 0.3573842417596775, 0.6426157582403225, 0.8825276619647323),
         (0.02223016900205193, 0.09914882018041624, 0.17828036833732686, 0.16700730914687165)),
        ((0.08488805186071646, 0.2655756032646429, 0.5, 0.7344243967353571, 0.9151119481392835),
         (0.011749611932412881, 0.05733052003576627, 0.12190476190476185, 0.15854217056916514,
          0.1266634117483701)),
        ((0.06412992574519671, 0.2041499092834288, 0.3953503910487606, 0.6046496089512394, 0.7958500907165712,
          0.9358700742548033),
         (0.006756223220456048, 0.0348200833625132, 0.08153287287990951, 0.12469652444944244, 0.135741262879239,
          0.0985958903512969)))):
    NODES[_i, :len(_u)] = _u
    WEIGHTS[_i, :len(_w)] = _w
X_LIMITS = np.array([0.007, 0.075, 0.3, 0.7, 1.3])
"""Largest |X| of each rule (within 4e-16 of F1)."""
