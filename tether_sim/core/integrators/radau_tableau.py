"""Radau IIA, 3 stages, order 5 (Hairer & Wanner's RADAU5): tableau and the constants of its Newton solve.

Coefficients as in Hairer & Wanner, "Solving Ordinary Differential Equations II" (IV.8, the RADAU5 code),
copied from SciPy's ``scipy/integrate/_ivp/radau.py`` (BSD-3-Clause) so the bead integrator
(:mod:`tether_sim.core.integrators.beads_radau`) does not call SciPy.  The stage matrix is
A = T diag(1/MU_REAL, 1/MU_COMPLEX, conj) T^-1: Newton on the 3 stages of a system with Jacobian J needs one
real factorisation of (MU_REAL / h - J) and one complex one of (MU_COMPLEX / h - J).
"""

import numpy as np

S6 = 6.0 ** 0.5

C = np.array([(4.0 - S6) / 10.0, (4.0 + S6) / 10.0, 1.0])
"""Stage nodes c_i."""
A = np.array([[(88.0 - 7.0 * S6) / 360.0, (296.0 - 169.0 * S6) / 1800.0, (-2.0 + 3.0 * S6) / 225.0],
              [(296.0 + 169.0 * S6) / 1800.0, (88.0 + 7.0 * S6) / 360.0, (-2.0 - 3.0 * S6) / 225.0],
              [(16.0 - S6) / 36.0, (16.0 + S6) / 36.0, 1.0 / 9.0]])
"""Stage matrix a_ij; its last row is the weights b_j (stiffly accurate)."""
E = np.array([-13.0 - 7.0 * S6, -13.0 + 7.0 * S6, -1.0]) / 3.0
"""Error estimate: err = (MU_REAL / h - J)^-1 (f(y_n) + Z^T E / h)."""

MU_REAL = 3.0 + 3.0 ** (2.0 / 3.0) - 3.0 ** (1.0 / 3.0)
MU_COMPLEX = (3.0 + 0.5 * (3.0 ** (1.0 / 3.0) - 3.0 ** (2.0 / 3.0))
              - 0.5j * (3.0 ** (5.0 / 6.0) + 3.0 ** (7.0 / 6.0)))
"""Eigenvalues of A^-1 (one real, a complex pair)."""

T = np.array([[0.09443876248897524, -0.14125529502095421, 0.03002919410514742],
              [0.25021312296533332, 0.20412935229379994, -0.38294211275726192],
              [1.0, 1.0, 0.0]])
TI = np.array([[4.17871859155190428, 0.32768282076106237, 0.52337644549944951],
               [-4.17871859155190428, -0.32768282076106237, 0.47662355450055044],
               [0.50287263494578682, -2.57192694985560522, 0.59603920482822492]])
"""Eigenvectors of A (T) and the inverse (TI): W = TI Z decouples the stages."""

P = np.array([[13.0 / 3.0 + 7.0 * S6 / 3.0, -23.0 / 3.0 - 22.0 * S6 / 3.0, 10.0 / 3.0 + 5.0 * S6],
              [13.0 / 3.0 - 7.0 * S6 / 3.0, -23.0 / 3.0 + 22.0 * S6 / 3.0, 10.0 / 3.0 - 5.0 * S6],
              [1.0 / 3.0, -8.0 / 3.0, 10.0 / 3.0]])
"""Dense output: y(t_n + x h) = y_n + (Z^T P) (x, x^2, x^3) (the collocation polynomial)."""

NEWTON_MAXITER = 6
MIN_FACTOR = 0.2
MAX_FACTOR = 10.0
SAFETY = 0.9
