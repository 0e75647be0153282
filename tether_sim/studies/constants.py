"""Constants of the studies that the command line's parser needs.

This module imports nothing, so ``tether-sim --help`` lists the options without loading numpy or the
compiled kernels that the studies themselves pull in.
"""

from __future__ import annotations

__all__ = ["MODES"]

MODES = ("deploy", "retrieve")
"""The manoeuvres of the reel map (:mod:`tether_sim.studies.reelmap`): deployment and retrieval."""
