"""Figures of tether_sim (matplotlib, Agg backend, PNG files).

Every function writes one PNG and returns its path.  matplotlib is imported
inside the functions with the non-interactive Agg backend, so importing this
module is cheap and no display is ever needed.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Sequence

import numpy as np

from .schema import ParameterError

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

__all__ = ["plot_libration", "night_intervals", "new_figure", "save_figure"]

TWO_PI = 2.0 * math.pi
NIGHT_COLOR = "0.82"
DPI = 110


def new_figure(width_in: float = 8.0, height_in: float = 4.2) -> tuple["Figure", "Axes"]:
    """A figure and axes on the Agg canvas (no pyplot state, safe in threads and workers)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width_in, height_in), dpi=DPI)
    FigureCanvasAgg(fig)
    return fig, fig.add_subplot(1, 1, 1)


def save_figure(fig: "Figure", out: str | Path) -> Path:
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

