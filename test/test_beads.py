"""The bead tether's integration (tether_sim.core.beads, core/integrators/beads_radau.py).

References: scipy's Radau on the same equations, the Jacobi integral (B3) and the damping work, the rigid
model in the stiff light limit, and the static equilibrium of the bowed start.
"""

from __future__ import annotations

import numpy as np
import pytest

from tether_sim.core import beads, beads_kernels
from tether_sim.core import tether as tt
from tether_sim.core.simulation import Simulation
from tether_sim.errors import ParameterError


def _dyneema_sim(n: int, orbits: float, d_m: float = 0.5e-3, **extra: object) -> Simulation:
    lam, ea = tt.DYNEEMA[d_m]
    return Simulation.from_scenario("paper_fig4", orbits=orbits, tether_model="beads", tether_segments=n,
                                    tether_diameter_m=d_m, tether_linear_density_kg_m=lam,
                                    tether_axial_stiffness_n=ea, tether_drag_coefficient=2.2, **extra)


def test_compiled_radau_matches_scipy_radau() -> None:
    """The compiled Radau IIA and scipy's (sparse LU) agree to 1e-9 rad on the chord, 1e-6 m on the beads."""
    sim = _dyneema_sim(4, 0.02)
    m = beads.BeadModel.from_sim(sim)
    ours = beads.integrate(m, sim, rtol=1e-9, atol_m=1e-6)
    ref = beads.integrate(m, sim, rtol=1e-9, atol_m=1e-6, method="scipy")
    assert np.array_equal(ours.psi, ref.psi)
    assert np.max(np.abs(ours.chord[:, 0] - ref.chord[:, 0])) < 1e-9
    assert np.max(np.abs(ours.states[:, :12] - ref.states[:, :12])) < 1e-6  # bead positions, m
    assert ours.steps > 0 and ours.rhs_calls > 0


def test_bowed_start_is_the_static_equilibrium_about_the_rigid_chord() -> None:
    """Inner beads at rest under gravity, tension and drag; the chord keeps the rigid model's start angle."""
    sim = _dyneema_sim(20, 0.05)
    m = beads.BeadModel.from_sim(sim)
    straight = m.initial_state(sim.theta_start, 0.0, 0.0, 0.0, sim.length_start_m, 0.0,
                               beads._rigid_tension_n(sim, 0.0, 0.0))
    mid = 0.5 * np.add(*sim.schedule.intervals())[0]
    rho = float(sim.model.density(mid))
    bowed = m.bowed_state(straight, sim.psi_start, rho, 0.0, 0.0)
    assert beads.chord(bowed, 20)[0] == pytest.approx(sim.theta_start, abs=1e-12)
    out = np.empty(6 * 20 + 1)
    rest = m.rest_lengths(sim.length_start_m)
    beads._rhs(sim.psi_start, bowed, 20, m.radius_m, 1.0 / m.masses_kg, m.mass_sub_kg / m.masses_kg[-1], rest, 0.0,
               m.ea_n, m.damping(rest), m.omega_rad_s, m.drag_scale_m_per_rho * rho, m.tether_drag_per_rho * rho,
               0.0, *m.wind, False, out)
    acc = out[60:120].reshape(20, 3)
    # the rounding floor of the elastic forces: EA / (L m omega^2) times the spacing of doubles at 1 km
    floor = m.ea_n / m.rest0_m / m.masses_kg[0] / m.omega_rad_s ** 2 * np.spacing(1000.0)
    assert floor < 1e-2  # rad^-2 m, against the gravity-gradient scale 3 l = 3000 and a tension force of ~1e4
    assert np.max(np.abs(acc[:-1])) < 3.0 * floor
    u = bowed[57:60] / np.linalg.norm(bowed[57:60])
    assert abs(acc[-1] @ u) < 3.0 * floor
    bow = beads.shape(bowed, 20)[1]
    assert 2.0 < bow < 20.0  # m: the drag bows a 0.5 mm tether by metres
    # started bowed, the beads stay near their equilibrium over the first day arc (no transverse ringing);
    # started straight, they swing through the bow
    ring = {}
    for start in ("bowed", "straight"):
        run = beads.integrate(m, sim, start=start)
        ring[start] = max(abs(beads.shape(s, 20)[1] - bow) for s in run.states)
    assert ring["bowed"] < 0.1 * bow < ring["straight"]


def _no_drag_sim(n: int, orbits: float, zeta: float, lam: float, ea: float) -> Simulation:
    return Simulation.from_scenario("paper_fig4", tether_model="beads", tether_segments=n,
                                    tether_linear_density_kg_m=lam, tether_axial_stiffness_n=ea,
                                    tether_damping_ratio=zeta, rho_day_kg_m3=0.0, rho_night_kg_m3=0.0,
                                    initial_theta_deg=20.0, orbits=orbits)


def _jacobi(m: beads.BeadModel, run: beads.BeadRun) -> np.ndarray:
    rest = m.rest_lengths(1000.0)
    return np.array([beads.jacobi(m, s, rest) for s in run.states])


def test_jacobi_integral_conserved() -> None:
    """(B3), no drag, damping or reel, 1 mm Dyneema N = 20, 1 orbit: constant to 1e-10 relative.

    (benchmarks/bench_beads.py checks 1e-9 over 10 orbits.)
    """
    sim = _no_drag_sim(20, 1.0, 0.0, *tt.DYNEEMA[1e-3])
    m = beads.BeadModel.from_sim(sim)
    run = beads.integrate(m, sim, rtol=1e-10, atol_m=1e-6)
    js = _jacobi(m, run)
    assert np.max(np.abs(js - js[0])) < 1e-10 * np.max(np.abs(js))


def test_damping_work_is_the_jacobi_loss() -> None:
    """With dashpots the Jacobi integral falls by the integrated dashpot power, to 1e-10 of J (1e-5 of the loss)."""
    sim = _no_drag_sim(4, 1.0, 0.5, 5e-3, 200.0)
    m = beads.BeadModel.from_sim(sim)
    run = beads.integrate(m, sim, rtol=1e-10, atol_m=1e-6)
    js = _jacobi(m, run)
    work = run.states[:, -1]
    assert work[-1] > 1e-7 * np.max(np.abs(js))  # the dashpots take a measurable share
    assert np.max(np.abs(js - js[0] + work)) < 1e-10 * np.max(np.abs(js))


@pytest.mark.slow
def test_stiff_light_limit_is_the_rigid_model() -> None:
    """EA = 1e6 N, lambda = 1e-6 kg/m, N = 4, Hill gravity: theta within 1e-4 rad of the rigid model over 3 orbits.

    The paper's case sits at its resonance, so differences grow over the orbits; the rigid reference carries
    the same tether mass (its inertia ratio k_I).  benchmarks/bench_beads.py prints the table in N and EA.
    """
    orbits = 3.0
    rigid = Simulation.from_scenario("paper_fig4", orbits=orbits, tether_linear_density_kg_m=1e-6).run()
    sim = Simulation.from_scenario("paper_fig4", orbits=orbits, tether_model="beads", tether_segments=4,
                                   tether_linear_density_kg_m=1e-6, tether_axial_stiffness_n=1e6)
    run = beads.integrate(beads.BeadModel.from_sim(sim, hill=True), sim)
    theta = np.interp(rigid.psi, run.psi, run.chord[:, 0])
    assert np.max(np.abs(theta - rigid.theta)) < 1e-4
    assert np.ptp(rigid.theta) > 0.5  # the libration grows: the comparison covers the resonance


def test_simulation_run_reports_the_chord_and_the_shape() -> None:
    """Simulation.run on beads: the chord starts at the rigid start angle; the shape and the bow in ``final``."""
    sim = _dyneema_sim(20, 0.2)
    res = sim.run()
    assert res.theta[0] == pytest.approx(sim.theta_start, abs=1e-12)
    assert res.length_m[0] == pytest.approx(1000.0, rel=1e-4)  # stretched by T L / EA
    assert res.tether_shape_m is not None and res.tether_shape_m.shape == (21, 3)
    assert np.allclose(res.tether_shape_m[0], 0.0)
    assert 2.0 < (res.max_bow_m or 0.0) < 50.0


def test_advance_step_by_step_is_the_whole_run_to_the_bit() -> None:
    """advance() over the run's steps (density held per step, the carry handed on, as the Stepper does) gives
    integrate()'s bits: every sample's state and every crossing, over 0.62 orbit (across the day/night switch)."""
    sim = _dyneema_sim(4, 0.62, 1e-3)
    m = beads.BeadModel.from_sim(sim)
    whole = beads.integrate(m, sim)
    assert sim.switches().size == 1 and whole.steps > sim.schedule.n_steps
    pa, pb = sim.schedule.intervals()
    rho = sim._step_densities(pa, pb)
    y = beads.start_state(m, sim)
    assert np.array_equal(y, whole.states[0])
    total, carry, events = sim.length_start_m, beads.Carry.new(4), []
    for k in range(pa.size):
        y, total, ev, calls = beads.advance(m, y, float(pa[k]), float(pb[k]), float(rho[k]), 0.0, 0.0, 0.0, total,
                                            carry)
        events += [te for te, _ in ev]
        assert calls > 0 and np.array_equal(y, whole.states[k + 1])
    assert events == [c[0] for c in whole.crossings]
    assert carry.stats[0] == whole.steps


def test_step_ends_leave_no_sliver_step() -> None:
    """N = 8, EA 1e6 N, lambda 1e-6 kg/m (axial modes ~1e7 omega): the run passes the day/night switch.

    A step cut at a schedule step's end by rounding short of it left a ~1e-16 rad step to take, whose size the
    next step inherited ("step size too small" at the switch); the cut ends the step at its end and hands on
    the controller's step.
    """
    sim = Simulation.from_scenario("paper_fig4", orbits=0.65, tether_model="beads", tether_segments=8,
                                   tether_linear_density_kg_m=1e-6, tether_axial_stiffness_n=1e6)
    m = beads.BeadModel.from_sim(sim, hill=True)
    pa, pb = sim.schedule.intervals()
    rho = sim._step_densities(pa, pb)
    y, total, carry = beads.start_state(m, sim), sim.length_start_m, beads.Carry.new(8)
    smallest = np.inf
    for k in range(pa.size):
        y, total, _, _ = beads.advance(m, y, float(pa[k]), float(pb[k]), float(rho[k]), 0.0, 0.0, 0.0, total, carry)
        smallest = min(smallest, carry.state[0])
    assert pb[-1] > sim.switches()[0]
    assert smallest > 1e-7  # rad: the carried step stays the controller's, never a sliver


def _reeled(rate_m_s: float, orbits: float) -> tuple[Simulation, list[tuple[float, float, float, float]]]:
    """A 1 mm tether of 4 segments (no tether drag: no bow) paid out / taken up at ``rate_m_s`` from the start (the
    length law moves the start with the reel) by commands to the Stepper: (expected rest length l0 + integral of
    the rate (floored), the rest length, the chord, the sum of the segments' extensions) at every step end."""
    sim = Simulation.from_scenario("paper_fig4", orbits=orbits, tether_model="beads", tether_segments=4,
                                   length_rate_m_s=rate_m_s, length_min_m=775.0, tether_linear_density_kg_m=4.6e-4,
                                   tether_axial_stiffness_n=4e4)
    st = sim.stepper()
    assert st.beads is not None
    om, expect, rows = sim.config.omega_rad_s, sim.length_start_m, []
    while not st.done:
        a, b = st.peek()
        st.advance(sim.model.step_density(a, b), rate_m_s)
        expect = max(expect + rate_m_s * (b - a) / om, beads.shortest_rest_m(st.beads))
        ext = st.segment_lengths_m - st.beads.rest_lengths(st._rest_total_m)
        rows.append((expect, st._rest_total_m, st.length_m, float(np.sum(ext))))
    return sim, rows


def test_reel_commands_pay_out_the_deployer_segment_and_the_chord_follows() -> None:
    """0.5 m/s for 0.05 orbit: the rest length is l0 + the integral of the rate (1e-9 m), the chord that within
    twice the tether's stretch (sum of the extensions, ~2 mm: the axial ringing about it); the other segments
    keep their rest length."""
    _, rows = _reeled(0.5, 0.05)
    arr = np.array(rows)
    assert arr[-1, 1] - 1000.0 > 100.0  # m paid out
    assert np.max(np.abs(arr[:, 1] - arr[:, 0])) < 1e-9
    assert np.all(arr[:, 3] > 0.0)  # taut throughout
    assert np.all(np.abs(arr[:, 2] - arr[:, 0]) < 2.0 * arr[:, 3])


def test_reel_commands_stop_at_the_shortest_deployer_segment() -> None:
    """Taken up at 0.5 m/s, the deployer-side segment stops at MIN_FIRST_SEGMENT of the others (775 m for four
    segments of 250 m) and the reel stays there; the chord follows the rest length until then.  A length law
    taking the tether shorter is refused, naming length_min_m."""
    with pytest.raises(ParameterError, match="length_min_m"):
        Simulation.from_scenario("paper_fig4", tether_model="beads", tether_segments=4, length_rate_m_s=-0.5,
                                 length_min_m=774.0, tether_linear_density_kg_m=4.6e-4)
    sim, rows = _reeled(-0.5, 0.1)
    arr = np.array(rows)
    floor = (3 + beads.MIN_FIRST_SEGMENT) * 250.0
    assert np.max(np.abs(arr[:, 1] - arr[:, 0])) < 1e-9
    stopped = arr[:, 1] == floor
    assert stopped[-1] and np.all(stopped[np.argmax(stopped):])
    before = ~stopped
    assert np.all(np.abs(arr[before, 2] - arr[before, 0]) < 2.0 * arr[before, 3])


def _jolted(zeta: float) -> tuple[beads.BeadModel, Simulation, np.ndarray]:
    """0.5 mm Dyneema, N = 20, no drag, hanging straight; bead 10 moved out by 1 cm: segment 10 stretched by 1 cm
    (2.6 N), segment 11 slack by 1 cm."""
    lam, ea = tt.DYNEEMA[0.5e-3]
    sim = Simulation.from_scenario("paper_fig4", orbits=0.01, tether_model="beads", tether_segments=20,
                                   tether_linear_density_kg_m=lam, tether_axial_stiffness_n=ea,
                                   tether_damping_ratio=zeta, rho_day_kg_m3=0.0, rho_night_kg_m3=0.0,
                                   initial_theta_deg=0.0)
    m = beads.BeadModel.from_sim(sim)
    y = beads.start_state(m, sim, "straight")
    y[27] += 0.01
    return m, sim, y


@pytest.mark.parametrize("zeta", [0.05, 0.5])
def test_a_damped_segment_going_taut_does_not_stop_the_run(zeta: float) -> None:
    """The jolted tether rings, its segments going slack and taut, and settles (zeta > 0) to the hanging stretch.

    With the Kelvin-Voigt dashpot switched on at e = 0 the tension jumps by c e' there and the run stopped at
    its first step ("step size too small"); the dashpot engages over DASHPOT_RAMP_STRAIN.
    """
    m, sim, y = _jolted(zeta)
    pa, pb = sim.schedule.intervals()
    total, carry = sim.length_start_m, beads.Carry.new(20)
    for k in range(pa.size):
        y, total, _, _ = beads.advance(m, y, float(pa[k]), float(pb[k]), 0.0, 0.0, 0.0, 0.0, total, carry)
    e = beads.segment_lengths(y, 20) - m.rest_lengths(total)
    assert np.ptp(e) < 0.01 * np.mean(e) and 2e-4 < np.mean(e) < 5e-4  # m: settled, taut, T L / EA


def test_jacobian_of_the_dashpot_ramp_is_its_derivative() -> None:
    """The analytic Jacobian blocks against central differences of (B1)-(B2) for a segment inside the dashpot's
    ramp (e = DASHPOT_RAMP_STRAIN L / 2, stretching) and the others taut, zeta 0.5: within 1e-6 of the largest
    entry."""
    m, sim, y = _jolted(0.5)
    n, rest = 20, m.rest_lengths(sim.length_start_m)
    seg = y[27:30] - y[24:27]
    target = rest[9] * (1.0 + 0.5 * beads_kernels.DASHPOT_RAMP_STRAIN)
    y[27:30] = y[24:27] + seg * target / np.linalg.norm(seg)  # bead 10 put inside segment 10's ramp
    y[87:90] += 0.5 * seg / np.linalg.norm(seg)  # and moving outward along it
    args = (n, m.radius_m, 1.0 / m.masses_kg, m.mass_sub_kg / m.masses_kg[-1], rest, 0.0, m.ea_n, m.damping(rest),
            m.omega_rad_s, 0.0, 0.0, 0.0, *m.wind, False)
    jac = np.empty((6 * n + 1, 6 * n + 1))
    beads._jac(y, n, m.radius_m, 1.0 / m.masses_kg, rest, 0.0, m.ea_n, m.damping(rest), m.omega_rad_s, False, jac)
    num = np.empty_like(jac)
    hi, lo = np.empty(6 * n + 1), np.empty(6 * n + 1)
    for i in range(6 * n):
        step = 1e-6 if i < 3 * n else 1e-4
        yp, ym = y.copy(), y.copy()
        yp[i] += step
        ym[i] -= step
        beads._rhs(0.0, yp, *args, hi)
        beads._rhs(0.0, ym, *args, lo)
        num[:, i] = (hi - lo) / (2.0 * step)
    rows = slice(3 * n, 6 * n)
    assert np.max(np.abs(jac[rows, :6 * n] - num[rows, :6 * n])) < 1e-6 * np.max(np.abs(jac[rows, :6 * n]))
