"""The environment that keeps a ROS 2 run on this machine: loopback-only discovery, in the words of each distro.

Humble knows only ``ROS_LOCALHOST_ONLY=1``; Jazzy and later use ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``
(Jazzy still honours the old variable with a deprecation warning, Kilted ignores it).  The distro is the
one the shell sourced (``ROS_DISTRO``, set by every ROS install's setup script); without it (the Kilted
wheels from PyPI) it is Kilted.  No ROS import here: the CLI, the demo, the launch file and the tests use it.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, MutableMapping

__all__ = ["LEGACY_DISTROS", "distro", "loopback_variables", "apply_loopback", "loopback_env"]

LEGACY_DISTROS = ("foxy", "galactic", "humble", "iron")
"""Distros whose rmw reads ``ROS_LOCALHOST_ONLY`` (Iron reads both; the legacy variable is the safe one)."""


def distro(env: Mapping[str, str] | None = None) -> str:
    """The ROS distro of ``env`` (default: this process's environment), lower case; ``kilted`` without one."""
    return (env if env is not None else os.environ).get("ROS_DISTRO", "").strip().lower() or "kilted"


def loopback_variables(env: Mapping[str, str] | None = None) -> dict[str, str]:
    """The variable(s) that make discovery loopback-only on the distro of ``env``."""
    if distro(env) in LEGACY_DISTROS:
        return {"ROS_LOCALHOST_ONLY": "1"}
    return {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}


def apply_loopback(env: MutableMapping[str, str], force: bool = True) -> MutableMapping[str, str]:
    """Set the loopback variable(s) in ``env`` (``force=False``: keep a discovery setting the user made)."""
    user_chose = any(k in env for k in ("ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_LOCALHOST_ONLY", "ROS_STATIC_PEERS"))
    if force or not user_chose:
        env.update(loopback_variables(env))
    return env


def loopback_env(base: Mapping[str, str] | None = None, force: bool = True) -> dict[str, str]:
    """A copy of ``base`` (default os.environ) with loopback-only discovery (see :func:`apply_loopback`)."""
    env = dict(os.environ if base is None else base)
    apply_loopback(env, force)
    return env
