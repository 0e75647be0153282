"""The causal fork bound (P3) of control/causal.py: the common past of histories, and what its schedules keep.

Independent checks: the common past against the step densities of the simulator's own density history, and
each schedule of (P3) replayed in the library's closed loop (core's RK8 step) against (P3)'s RK4 model.
"""

from __future__ import annotations

import numpy as np
import pytest

from tether_sim.control.causal import fork_bound, shared_steps
from tether_sim.control.clairvoyant import _setup
from tether_sim.control.uncertainty import run_case

E = 1e-9
BASE = np.array([[1.25, 0.8], [1.25, 0.8], [1.25, 0.8]]) * E


def _fork(orbit: int, arc: int) -> np.ndarray:
    h = BASE.copy()
    h[orbit:, arc] = 0.8 * E if BASE[orbit, arc] > E else 1.25 * E
    return h


def test_the_common_past_ends_with_the_first_step_of_the_first_arc_that_differs():
    hs = [BASE, _fork(2, 0), _fork(1, 1), _fork(2, 1)]
    got = shared_steps(hs, {"orbits": 3.0})
    c = [_setup(h, {"orbits": 3.0}, "paper_fig4")[4] for h in hs]
    for i, (parent, steps) in enumerate(got, start=1):
        assert np.array_equal(c[i][:steps - 1], c[parent][:steps - 1])  # alike before it
        assert c[i][steps - 1] != c[parent][steps - 1]  # the step a law commands before it can know
        # no earlier history shares more of its past
        for j in range(i):
            d = np.flatnonzero(c[i] != c[j])
            assert d[0] + 1 <= steps
    assert [parent for parent, _ in got] == [0, 0, 0]  # each shares its longest past with BASE
    assert got[1][1] < got[0][1] < got[2][1]  # orbit 1's night, then orbit 2's day, then orbit 2's night


@pytest.mark.slow  # a (P3) of two 3-orbit histories: ~20 s unloaded
def test_the_fork_schedules_share_their_past_and_replay_in_the_plant():
    hs = [BASE, _fork(2, 0)]
    starts = [run_case("robust", {"orbits": 3.0}, history=h)[0].length_rate_m_s[1:] for h in hs]
    f = fork_bound(hs, starts, {"orbits": 3.0}, max_iter=40)
    (parent, steps), = f.shared
    assert parent == 0
    assert np.array_equal(f.u_m_s[1, :steps], f.u_m_s[0, :steps])
    assert not np.array_equal(f.u_m_s[1], f.u_m_s[0])  # after the fork the schedules may differ, and do
    assert np.max(np.abs(f.u_m_s)) <= 0.2 + 1e-12
    assert f.pp_deg == max(f.pp_each_deg)
    assert f.pp_deg <= f.start_pp_deg  # never worse than the (causal) law it started from
    assert f.replay_pp_deg == pytest.approx(f.pp_each_deg, abs=0.02)  # RK4 model against the plant's RK8
