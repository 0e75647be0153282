"""Subcommands of ``tether-sim``; each module registers itself with :func:`tether_sim.cli.register`."""

from . import bag, plot, reelmap, resonance, simulate, sweep  # noqa: F401
