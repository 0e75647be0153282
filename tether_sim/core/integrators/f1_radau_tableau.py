"""Quadrature rules of the tether drag's moment F1(X) = int_0^1 u exp(X u) du (data, no code).

Weight u on [0, 1], f(u) = exp(X u): the value f(0) = 1 and the slope f'(0) = X at u = 0 (a double node: both
cost no series), the node u = 1 (f(1) = E, the subsatellite's density factor itself) and J free nodes::

    F1(X) ~ ALPHA + BETA X + W_END exp(X) + sum_i WEIGHTS_i exp(NODES_i X)

so a rule costs J exponential series.  The free nodes are the roots of the Jacobi polynomial P_J^{(1,3)}
(scipy.special.roots_jacobi(J, 1, 3), orthogonal for the weight u^3 (1 - u) of the rule's node polynomial
u^2 (u - 1) times the weight u) mapped to [0, 1]; the J + 3 weights solve the moment equations
sum w u^m = 1 / (m + 2), m <= J + 2 (in exact rational arithmetic from the float nodes), so the rule is exact
for polynomials of degree 2 J + 2 (the error is the X^(2J+3) term of F1's series).  Rows: J = 2 .. 5.
X_LIMITS[J - 2] is the largest |X| where the rule stays within 4e-16 relative of F1(X) (measured in rational
arithmetic from the float data against the exact power series sum_m X^m / (m! (m + 2)) on a grid of step
0.001, X of both signs, rounded down).
"""

from __future__ import annotations

import numpy as np

__all__ = ["FREE_MIN", "NODES", "WEIGHTS", "ALPHA", "BETA", "W_END", "X_LIMITS"]

FREE_MIN = 2
"""Free nodes of the first row."""
NODES = np.zeros((4, 5))
"""Row J - 2: the J free nodes in (0, 1) (zeros after them)."""
WEIGHTS = np.zeros((4, 5))
"""Row J - 2: the weights of the free nodes."""
ALPHA = np.array([0.02249999999999997, 0.01000000000000001, 0.005102040816326546, 0.0028698979591836905])
"""The weight of f(0) = 1 of each rule."""
BETA = np.array([0.0016666666666666618, 0.0004761904761904771, 0.0001700680272108855, 7.08616780045362e-05])
"""The weight of f'(0) = X of each rule."""
W_END = np.array([0.055555555555555504, 0.03571428571428571, 0.02499999999999999, 0.01851851851851847])
"""The weight of the node u = 1 (E) of each rule."""
for _i, (_u, _w) in enumerate((
        ((0.44201873632215, 0.8079812636778501), (0.1771003571903003, 0.24484408725414425)),
        ((0.3091658306823316, 0.6167251483614256, 0.874109020956243),
         (0.09319873930526724, 0.18377371595334469, 0.17731325902710235)),
        ((0.2268579023105804, 0.4745523952137703, 0.7210622417830689, 0.9108607940259138),
         (0.052134781142040995, 0.12180633784982643, 0.16355706219942578, 0.13239977799238026)),
        ((0.17300009244932035, 0.3725016201333671, 0.5898839159441187, 0.7882643875633372, 0.9334928410527139),
         (0.03101662564998108, 0.07987792349543239, 0.12625895465131418, 0.1394636989328332,
          0.10199438079273701)))):
    NODES[_i, :len(_u)] = _u
    WEIGHTS[_i, :len(_w)] = _w
X_LIMITS = np.array([0.075, 0.29, 0.74, 1.42])
"""Largest |X| of each rule (within 4e-16 of F1)."""
