"""Figures of tether_sim (matplotlib, Agg backend, PNG files).

Every function writes one PNG and returns its path.  matplotlib is imported
inside the functions with the non-interactive Agg backend, so importing this
module is cheap and no display is ever needed.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from tether_sim.core.physics import TWO_PI
from tether_sim.errors import ParameterError

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    from tether_sim.studies.reelmap import ReelMap
    from tether_sim.studies.sweep_map import SweepResult

__all__ = ["plot_libration", "plot_sweep", "plot_floquet", "plot_density", "plot_sensitivity", "plot_cut",
           "plot_reel_maps", "night_intervals", "new_figure", "save_figure"]

NIGHT_COLOR = "0.82"
DPI = 110


def new_figure(width_in: float = 8.0, height_in: float = 4.2) -> tuple[Figure, Axes]:
    """A figure and axes on the Agg canvas (no pyplot state, safe in threads and workers)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width_in, height_in), dpi=DPI)
    FigureCanvasAgg(fig)
    return fig, fig.add_subplot(1, 1, 1)


def save_figure(fig: Figure, out: str | Path) -> Path:
    """Write ``fig`` as PNG to ``out`` (parent directories created); a write failure is a ParameterError."""
    out = Path(out)
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(out, format="png", dpi=DPI)
    except OSError as exc:
        raise ParameterError("out", f"cannot write {out}: {exc.strerror or exc}") from None
    return out


def night_intervals(psi_start: float, psi1: float, orbit_min: float, orbit_max: float) -> list[tuple[float, float]]:
    """Night arcs as (orbit_from, orbit_to) pairs clipped to ``[orbit_min, orbit_max]``.

    Night is ``psi1 <= Psi < psi1 + psi2`` (mod 2 pi) with ``psi2 = 2 (pi - psi1)``,
    and ``orbit = (Psi - psi_start) / 2 pi``.
    """
    psi2 = 2.0 * (math.pi - psi1)
    psi_lo = psi_start + TWO_PI * orbit_min
    psi_hi = psi_start + TWO_PI * orbit_max
    k = math.floor((psi_lo - psi1 - psi2) / TWO_PI)  # first night that may end after psi_lo
    out: list[tuple[float, float]] = []
    while True:
        a = psi1 + TWO_PI * k
        b = a + psi2
        if a >= psi_hi:
            break
        if b > psi_lo:
            out.append(((max(a, psi_lo) - psi_start) / TWO_PI, (min(b, psi_hi) - psi_start) / TWO_PI))
        k += 1
    return out


def plot_libration(orbit: np.ndarray, theta_rad: np.ndarray, *, psi_start: float, psi1: float,
                   crossings_orbit: Sequence[float] = (), out: str | Path, title: str = "") -> Path:
    """Libration angle against orbit number, like Fig. 4 of the paper.

    Parameters
    ----------
    orbit : ndarray
        Orbits since the start of the run, ``(Psi - psi_start) / 2 pi``, one per sample.
    theta_rad : ndarray
        Libration angle theta of every sample, rad.
    psi_start : float
        True anomaly at orbit 0, rad (the paper starts at ``-psi1``).
    psi1 : float
        Switch angle Psi_1, rad; the night arcs (``psi1 <= Psi < psi1 + psi2``) are shaded.
    crossings_orbit : sequence of float
        Orbits of the horizontal crossings; the first one is marked and annotated.
    out : str or Path
        PNG file to write.
    title : str
        Figure title.

    Returns
    -------
    Path
        ``out``.
    """
    orbit = np.asarray(orbit, dtype=float)
    theta = np.asarray(theta_rad, dtype=float)
    if orbit.ndim != 1 or orbit.shape != theta.shape or orbit.size < 2:
        raise ParameterError("theta", f"need two 1-D arrays of equal length >= 2 (orbit {orbit.shape}, "
                             f"theta {theta.shape})")
    if not 0.0 < psi1 < math.pi:
        raise ParameterError("psi1", f"must be in (0, pi) rad, got {psi1!r}")
    deg = np.degrees(theta)
    fig, ax = new_figure()
    o_min, o_max = float(np.nanmin(orbit)), float(np.nanmax(orbit))
    for i, (a, b) in enumerate(night_intervals(psi_start, psi1, o_min, o_max)):
        ax.axvspan(a, b, color=NIGHT_COLOR, lw=0, zorder=0, label="night (Earth shadow)" if i == 0 else None)
    ax.plot(orbit, deg, color="C0", lw=1.2, label=r"$\theta$", zorder=2)
    for i, y in enumerate((90.0, -90.0)):
        ax.axhline(y, color="C3", ls="--", lw=1.0, zorder=1, label="local horizontal" if i == 0 else None)
    ax.axhline(0.0, color="0.4", lw=0.6, zorder=1)
    crossings = [float(c) for c in crossings_orbit if math.isfinite(c)]
    if crossings:
        first = crossings[0]
        th_first = float(np.interp(first, orbit, deg))
        y_mark = 90.0 if th_first >= 0 else -90.0
        ax.plot([first], [y_mark], "o", color="C3", ms=6, zorder=3)
        ax.annotate(f"first crossing\norbit {first:.2f} (during orbit {math.floor(first) + 1})",
                    xy=(first, y_mark), xytext=(-12, -40 if y_mark > 0 else 40), textcoords="offset points",
                    ha="right", va="center", arrowprops={"arrowstyle": "->", "color": "C3"}, fontsize=9,
                    color="C3", bbox={"boxstyle": "round", "fc": "white", "ec": "C3", "alpha": 0.9})
    top = max(100.0, float(np.nanmax(np.abs(deg))) * 1.05) if np.isfinite(deg).any() else 100.0
    ax.set_ylim(-top, top)
    ax.set_xlim(o_min, o_max)
    ax.set_xlabel("orbit number (orbits since start)")
    ax.set_ylabel(r"libration angle $\theta$ [deg]")
    if title:
        ax.set_title(title, fontsize=10)
    ax.legend(loc="upper left", fontsize=8, framealpha=0.9)
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    return save_figure(fig, out)



def _log_edges(values: np.ndarray) -> np.ndarray:
    """Cell edges of a log-spaced (or single-valued) grid axis."""
    v = np.asarray(values, dtype=float)
    if v.size == 1:
        return np.array([v[0] / 1.1, v[0] * 1.1])
    lv = np.log(v)
    mid = 0.5 * (lv[1:] + lv[:-1])
    return np.asarray(np.exp(np.concatenate([[2 * lv[0] - mid[0]], mid, [2 * lv[-1] - mid[-1]]])))


def _lin_edges(values: np.ndarray) -> np.ndarray:
    v = np.asarray(values, dtype=float)
    if v.size == 1:
        return np.array([v[0] - 1.0, v[0] + 1.0])
    mid = 0.5 * (v[1:] + v[:-1])
    return np.concatenate([[2 * v[0] - mid[0]], mid, [2 * v[-1] - mid[-1]]])


def _in_map(y: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """Only the part of an Eq. (10) line inside the map (NaN elsewhere): the line is inf where a density is 0
    and far off the axis where one is tiny, which would drag the log autoscale to an overflow."""
    lo, hi = edges[0] / 10.0, edges[-1] * 10.0
    return np.where(np.isfinite(y) & (y > lo) & (y < hi), y, np.nan)


def _crosses(z: np.ndarray, level: float) -> bool:
    """True when finite values of ``z`` lie on both sides of ``level`` (a contour there has a line)."""
    f = np.asarray(z, float)
    f = f[np.isfinite(f)]
    return bool(f.size) and f.min() < level < f.max()


def plot_sweep(result: SweepResult, *, out: str | Path, title: str = "", floquet_overlay: bool = True) -> Path:
    """Resonance map: orbits to the first horizontal crossing over (altitude, C_D A/(m l)).

    Colour: the crossing orbit (the run length where there is none); hatched grey: C_i >= 3 (no steady
    state).  Lines: Eq. (10) for the night (solid) and day (dashed) density; with ``floquet_overlay`` the
    Floquet condition of the whole orbit (libration phase per orbit = 2 pi, dotted) and the parametric
    instability region |tr M| > 2 (outlined).
    """
    from matplotlib.colors import ListedColormap

    from tether_sim.studies.floquet import floquet, orbit_phase
    from tether_sim.studies.sweep_map import STATUS_NO_STEADY_STATE

    fig, ax = new_figure(8.4, 5.2)
    h, b = result.altitude_km, result.ballistic
    he, be = _lin_edges(h), _log_edges(b)
    z = result.orbits_to_crossing.T  # (ballistic, altitude) for pcolormesh
    mesh = ax.pcolormesh(he, be, np.ma.masked_invalid(z), cmap="magma", vmin=0.0, vmax=result.orbits,
                         shading="flat")
    cb = fig.colorbar(mesh, ax=ax, pad=0.02)
    cb.set_label(f"orbits to first horizontal crossing (= {result.orbits:g}: none)")
    bad = (result.status == STATUS_NO_STEADY_STATE).T.astype(float)
    if bad.any():
        ax.pcolormesh(he, be, np.ma.masked_equal(bad, 0.0), cmap=ListedColormap(["0.6"]), shading="flat")
        if min(bad.shape) > 1:
            ax.contourf(h, b, bad, levels=[0.5, 1.5], colors="none", hatches=["//"])
        ax.plot([], [], "s", color="0.6", label=r"$C_i \geq 3$: no steady state")
    def finite(y: np.ndarray) -> np.ndarray:
        return _in_map(y, be)

    ax.plot(h, finite(result.resonance_ballistic(day=False)), color="cyan", lw=1.8,
            label=r"Eq. (10), night: $p_2 = 1$")
    ax.plot(h, finite(result.resonance_ballistic(day=True)), color="cyan", lw=1.4, ls="--",
            label=r"Eq. (10), day: $p_1 = 1$")
    if floquet_overlay and min(result.shape) > 1:
        psi1 = np.broadcast_to(result.psi1[:, None], result.shape)
        fl = floquet(result.c_day, result.c_night, psi1)
        phase = orbit_phase(result.c_day, result.c_night, psi1) / (2 * math.pi)
        levels = [v for v in (0.5, 1.0, 1.5) if _crosses(phase, v)]
        if levels:
            ax.contour(h, b, phase.T, levels=levels, colors="lime", linestyles=":", linewidths=1.4)
        ax.plot([], [], color="lime", ls=":", label=r"Floquet: phase/orbit $= 2\pi \cdot$ (1/2, 1, 3/2)")
        unstable = np.where(np.isfinite(fl.trace), np.abs(fl.trace) - 2.0, np.nan).T
        if _crosses(unstable, 0.0):
            ax.contour(h, b, unstable, levels=[0.0], colors="white", linewidths=1.0)
            ax.plot([], [], color="white", label=r"$|\mathrm{tr}\,M| = 2$ (parametric instability inside)")
    ax.set_yscale("log")
    ax.set_xlim(he[0], he[-1])
    ax.set_ylim(be[0], be[-1])
    ax.set_xlabel("altitude h [km]")
    ax.set_ylabel(r"$C_D A / (m \ell)$ [m$^2$ kg$^{-1}$ m$^{-1}$]")
    ax.set_title(title or f"first horizontal crossing in {result.orbits:g} orbits "
                 f"({result.params.get('density_model')})", fontsize=10)
    ax.legend(loc="lower left", fontsize=7, framealpha=0.85)
    fig.tight_layout()
    return save_figure(fig, out)


def plot_floquet(result: SweepResult, *, out: str | Path, title: str = "") -> Path:
    """Floquet map beside the simulation: the largest |theta| of the linearized and of the simulated motion.

    Both panels show max |theta| over the run (deg, same colour scale), the region |tr M| > 2 (white), the
    boundary of the points whose linearized motion reaches the horizontal within the run (cyan), the same
    boundary for the simulation (red, dashed) and Eq. (10) for the night density (orange), so the agreement
    of the linear analysis and the nonlinear map is read off directly.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from tether_sim.studies.floquet import floquet, linear_response
    from tether_sim.studies.sweep_map import STATUS_CROSSED, STATUS_NO_STEADY_STATE

    fig = Figure(figsize=(11.0, 4.6), dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, 2, sharey=True)
    h, b = result.altitude_km, result.ballistic
    he, be = _lin_edges(h), _log_edges(b)
    psi1 = np.broadcast_to(result.psi1[:, None], result.shape)
    fl = floquet(result.c_day, result.c_night, psi1)
    lin_cross, lin_peak = linear_response(result.c_day, result.c_night, psi1, result.orbits, samples=32)
    bad = result.status == STATUS_NO_STEADY_STATE
    lin_hit = np.where(bad, np.nan, np.isfinite(lin_cross).astype(float))
    sim_hit = np.where(bad, np.nan, (result.status == STATUS_CROSSED).astype(float))
    fields = (np.degrees(lin_peak), np.degrees(result.max_abs_theta))
    for ax, z, name in zip(axes, fields, ("linearized (Floquet map)", "simulation (Eq. 1)")):
        mesh = ax.pcolormesh(he, be, np.ma.masked_invalid(np.minimum(z, 180.0)).T, cmap="viridis", vmin=0,
                             vmax=180)
        if min(result.shape) > 1:
            unstable = np.where(np.isfinite(fl.trace), np.abs(fl.trace) - 2.0, np.nan).T
            if _crosses(unstable, 0.0):
                ax.contour(h, b, unstable, levels=[0.0], colors="white", linewidths=1.0)
            for hit, color, ls in ((lin_hit, "cyan", "-"), (sim_hit, "red", "--")):
                if _crosses(hit, 0.5):
                    ax.contour(h, b, hit.T, levels=[0.5], colors=color, linewidths=1.2, linestyles=ls)
        ax.plot(h, _in_map(result.resonance_ballistic(day=False), be), color="orange", lw=1.2)
        ax.set_yscale("log")
        ax.set_xlim(he[0], he[-1])
        ax.set_ylim(be[0], be[-1])
        ax.set_xlabel("altitude h [km]")
        ax.set_title(f"max |theta| in {result.orbits:g} orbits: {name}", fontsize=9)
    cb = fig.colorbar(mesh, ax=list(axes), pad=0.01, fraction=0.04)
    cb.set_label(r"max $|\theta|$ [deg] (grey/blank: $C_i \geq 3$)")
    axes[0].plot([], [], color="white", label=r"$|\mathrm{tr}\,M| = 2$")
    axes[0].plot([], [], color="cyan", label="linear motion reaches the horizontal")
    axes[0].plot([], [], color="red", ls="--", label="simulation reaches the horizontal")
    axes[0].plot([], [], color="orange", label=r"Eq. (10), $p_2 = 1$")
    axes[0].legend(loc="lower left", fontsize=7, framealpha=0.85)
    axes[0].set_ylabel(r"$C_D A / (m \ell)$ [m$^2$ kg$^{-1}$ m$^{-1}$]")
    if title:
        fig.suptitle(title, fontsize=10)
    return save_figure(fig, out)


def plot_density(altitude_km: np.ndarray, curves: Sequence[tuple[str, np.ndarray, str, str]], *, out: str | Path,
                 title: str = "", mark_km: float | None = None, mark_rho: float | None = None) -> Path:
    """Density against altitude (Fig. 1 analogue): log density on x, altitude on y, like the paper.

    ``curves`` holds ``(label, rho_kg_m3, colour, linestyle)``; ``mark_km``/``mark_rho`` mark one point
    (the paper's 160 km, rho_2 = 1.04e-9 kg/m^3).
    """
    fig, ax = new_figure(6.4, 5.2)
    for label, rho, color, ls in curves:
        ax.plot(np.asarray(rho, float), altitude_km, color=color, ls=ls, lw=1.6, label=label)
    if mark_km is not None and mark_rho is not None:
        ax.plot([mark_rho], [mark_km], "k*", ms=10, label=f"paper: h = {mark_km:g} km, " + r"$\rho_2$" +
                f" = {mark_rho:.3g}")
    ax.set_xscale("log")
    ax.set_xlabel(r"density $\rho$ [kg/m$^3$]")
    ax.set_ylabel("altitude h [km]")
    ax.set_ylim(float(np.min(altitude_km)), float(np.max(altitude_km)))
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8, loc="upper right")
    if title:
        ax.set_title(title, fontsize=10)
    fig.tight_layout()
    return save_figure(fig, out)


def plot_sensitivity(rho_day: np.ndarray, crossing_orbit: np.ndarray, *, orbits: float, out: str | Path,
                     reference_rho: float | None = None, rho_night: float | None = None,
                     band: tuple[float, float] = (8.0, 9.0), title: str = "") -> Path:
    """First-crossing orbit against the day density rho_1, with the paper's ninth-orbit band marked.

    ``crossing_orbit`` is NaN where the run of ``orbits`` orbits has no crossing (drawn at the top, open).
    """
    rho_day = np.asarray(rho_day, float)
    y = np.asarray(crossing_orbit, float)
    fig, ax = new_figure(8.0, 4.4)
    ax.axhspan(band[0], band[1], color="C2", alpha=0.2, lw=0, label=f"crossing during orbit {int(band[1])} "
               "(paper: 'in nine orbits')")
    inband = (y >= band[0]) & (y < band[1])
    ax.plot(rho_day, y, ".", color="C0", ms=3, label="first crossing (simulation)")
    ax.plot(rho_day[inband], y[inband], ".", color="C2", ms=4)
    none = ~np.isfinite(y)
    if none.any():
        ax.plot(rho_day[none], np.full(none.sum(), orbits), "|", color="0.5", ms=6,
                label=f"no crossing in {orbits:g} orbits")
    if reference_rho is not None:
        ax.axvline(reference_rho, color="C3", ls="--", lw=1.0, label=r"paper_fig4 $\rho_1$" + f" = {reference_rho:.5g}")
    if rho_night is not None and rho_day.min() <= rho_night <= rho_day.max():
        ax.axvline(rho_night, color="0.3", ls=":", lw=1.0, label=r"$\rho_1 = \rho_2$ (no forcing)")
    ax.set_xlabel(r"day density $\rho_1$ [kg/m$^3$]")
    ax.set_ylabel("orbits to the first horizontal crossing")
    ax.set_ylim(0, orbits * 1.04)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="lower left", framealpha=0.9)
    if title:
        ax.set_title(title, fontsize=10)
    fig.tight_layout()
    return save_figure(fig, out)


def plot_cut(ratio: np.ndarray, crossing_orbit: np.ndarray, max_theta_sim: np.ndarray, max_theta_lin: np.ndarray,
             unstable: np.ndarray, lines: Sequence[tuple[str | None, float, str, str]], *, orbits: float,
             out: str | Path, title: str = "") -> Path:
    """One altitude of the map: simulation and linear analysis against C_D A/(m l) over its Eq. (10) value.

    Top: max |theta| of the simulation and of the linearized motion (deg), |tr M| > 2 shaded; bottom: the
    simulated first-crossing orbit.  ``lines`` are vertical markers ``(label, x, colour, linestyle)``.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(8.4, 6.0), dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    top, bot = fig.subplots(2, 1, sharex=True, height_ratios=[3, 2])
    x = np.asarray(ratio, float)
    for ax in (top, bot):
        u = np.asarray(unstable, bool)
        edges = np.flatnonzero(np.diff(np.concatenate([[0], u.astype(int), [0]])))
        for i, (a, b) in enumerate(zip(edges[::2], edges[1::2])):
            ax.axvspan(x[a], x[min(b, x.size - 1)], color="C1", alpha=0.3, lw=0,
                       label=r"$|\mathrm{tr}\,M| > 2$ (parametric)" if i == 0 and ax is top else None)
        for label, xv, color, ls in lines:
            ax.axvline(xv, color=color, ls=ls, lw=1.1, label=label if ax is top else None)
    top.plot(x, np.degrees(max_theta_lin), color="C0", lw=1.2, label="linearized motion (Floquet map)")
    top.plot(x, np.degrees(max_theta_sim), color="k", lw=1.0, ls="--", label="simulation (Eq. 1)")
    top.axhline(90.0, color="C3", lw=0.8)
    top.set_ylim(0, 200)
    top.set_ylabel(f"max |theta| in {orbits:g} orbits [deg]")
    top.legend(fontsize=7, loc="upper left", ncol=2, framealpha=0.9)
    y = np.asarray(crossing_orbit, float)
    bot.plot(x, np.where(np.isfinite(y), y, np.nan), ".", color="k", ms=3)
    bot.set_ylim(0, orbits)
    bot.set_ylabel("first crossing orbit")
    bot.set_xlabel(r"$C_D A / (m \ell)$ / Eq. (10) value with $\rho_2$")
    for ax in (top, bot):
        ax.grid(True, alpha=0.3)
    if title:
        top.set_title(title, fontsize=10)
    return save_figure(fig, out)


def plot_reel_maps(maps: list[ReelMap], out: str) -> str:
    """One panel per map: bounded cells green, others coloured by the orbit of their first crossing."""
    from matplotlib.colors import ListedColormap

    n = len(maps)
    cols = 2 if n > 1 else 1
    rows = int(math.ceil(n / cols))
    fig, _ = new_figure(5.2 * cols, 3.6 * rows)
    fig.clear()
    for k, m in enumerate(maps):
        ax = fig.add_subplot(rows, cols, k + 1)
        x = np.log10(m.rate_m_s)
        z = np.where(m.bounded, np.nan, np.fmin(np.nan_to_num(m.first_crossing_orbit, nan=np.inf),
                                                np.nan_to_num(m.slack_orbit, nan=np.inf)))
        ax.pcolormesh(x, m.altitude_km, np.where(m.bounded, 1.0, np.nan), cmap=ListedColormap(["#7fc97f"]),
                      shading="nearest", vmin=0, vmax=1)
        pc = ax.pcolormesh(x, m.altitude_km, z, cmap="magma", shading="nearest", vmin=0,
                           vmax=max(1.0, float(np.nanmax(np.where(np.isfinite(z), z, np.nan))) if np.any(
                               np.isfinite(z)) else 1.0))
        fig.colorbar(pc, ax=ax, label="orbit of first horizontal crossing")
        ax.set_xlabel("log10 reel rate (m/s)")
        ax.set_ylabel("altitude (km)")
        dens = "day/night densities" if m.day_night else "uniform (mean) density"
        ax.set_title(f"{m.mode} {m.short_m:g} m <-> {m.long_m:g} m, {dens}\n(green: bounded)", fontsize=9)
    fig.tight_layout()
    return str(save_figure(fig, out))
