"""Shared test set-up: loopback-only DDS, a ROS domain of each test's own, condition waits.

Imported by pytest before any test module, so the loopback variable of the distro
(ROS_AUTOMATIC_DISCOVERY_RANGE, or ROS_LOCALHOST_ONLY on Humble: tether_sim.rosenv) is
set before rclpy (and Fast DDS) is ever loaded in this process.
"""

from __future__ import annotations

import hashlib
import itertools
import os
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import pytest
from hypothesis import HealthCheck, settings
from warm_up import warm_up

from tether_sim.rosenv import apply_loopback

os.environ.pop("ROS_STATIC_PEERS", None)
apply_loopback(os.environ)
# This pytest process's base domain; every test that starts ROS nodes takes its own next to it.
# TETHER_SIM_TEST_DOMAIN_BASE pins it, so that test runs in parallel checkouts never share a domain.
# Under pytest-xdist each worker (gw0, gw1, ...) takes its own share of the range above one base that every
# worker of the run derives alike (from the run's uid, not from its own pid), so workers never share one.
_WORKER = int(os.environ.get("PYTEST_XDIST_WORKER", "gw0")[2:] or 0)
_RUN_SEED = int(hashlib.sha256(os.environ.get("PYTEST_XDIST_TESTRUNUID", str(os.getpid())).encode()).hexdigest(), 16)
_SPAN = 230 // max(1, int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "2")))
_BASE = int(os.environ.get("TETHER_SIM_TEST_DOMAIN_BASE", _RUN_SEED % 230)) + _SPAN * _WORKER
_COUNTER = itertools.count()
os.environ["ROS_DOMAIN_ID"] = str(1 + (_BASE + next(_COUNTER)) % 230)  # the first of its range: its own

REPO = Path(__file__).resolve().parent.parent
SCENARIOS = REPO / "msg_configs"

# Hypothesis tiers (the fuzz tests): `fast` for `make test-fast`, `ci` (default) inside `make test`'s
# budget, `release` for a long hostile-input run (`make test-fuzz`). No deadline: a cold numba/matplotlib
# first call is not a failure; a hang is caught by pytest-timeout instead. `fast` and `ci` are derandomized
# (the same examples every run, so CI is reproducible); `release` explores new ones every run.
_FUZZ = dict(deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
             print_blob=True)
settings.register_profile("fast", max_examples=25, derandomize=True, **_FUZZ)
settings.register_profile("ci", max_examples=60, derandomize=True, **_FUZZ)
settings.register_profile("release", max_examples=3000, derandomize=False, **_FUZZ)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))

# Fixtures that start DDS participants or ROS child processes: a test using one is a `ros` test.
_ROS_FIXTURES = {"domain_id", "ros_env", "procs"}


def pytest_configure(config: pytest.Config) -> None:
    """Warm the numba cache once per test run (in the controlling process, not in each xdist worker).

    TETHER_SIM_TEST_NO_WARM_UP skips it: `make test` has already run test/warm_up.py beside lint."""
    if hasattr(config, "workerinput") or os.environ.get("TETHER_SIM_TEST_NO_WARM_UP"):
        return
    problem = warm_up()
    if problem:
        raise pytest.UsageError(problem)


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Mark every test that uses a ROS fixture ``ros`` (so `make test-fast` skips it whatever its file)."""
    for item in items:
        if _ROS_FIXTURES & set(getattr(item, "fixturenames", ())):
            item.add_marker(pytest.mark.ros)


def next_domain_id() -> int:
    """A ROS domain id (1..230) not used by another test of this session."""
    return 1 + (_BASE + next(_COUNTER)) % 230


def wait_for(cond: Callable[[], bool], timeout: float, what: str, poll: Callable[[], None] | None = None) -> None:
    """Wait until ``cond()`` holds; ``poll()`` (e.g. an executor spin_once) runs between checks."""
    deadline = time.monotonic() + timeout
    while not cond():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout:.0f} s waiting for {what}")
        if poll is not None:
            poll()
        else:
            time.sleep(0.02)


@pytest.fixture
def domain_id() -> int:
    """A fresh ROS domain id for this test (processes and in-process contexts)."""
    return next_domain_id()


@pytest.fixture
def ros_env(domain_id: int) -> dict[str, str]:
    """Environment for ROS child processes of this test: loopback discovery, the test's own domain."""
    from tether_sim.rosenv import loopback_env

    env = loopback_env()  # the variable each distro reads (ROS_LOCALHOST_ONLY on Humble)
    env["ROS_DOMAIN_ID"] = str(domain_id)
    env["PYTHONUNBUFFERED"] = "1"
    return env


class Processes:
    """Child processes of a test; all are ended (TERM, then KILL) when the test ends."""

    def __init__(self, env: dict[str, str]):
        self.env = env
        self.procs: list[subprocess.Popen] = []

    def start(self, *args: str, **kw) -> subprocess.Popen:
        kw.setdefault("stdout", subprocess.PIPE)
        kw.setdefault("stderr", subprocess.STDOUT)
        kw.setdefault("text", True)
        p = subprocess.Popen(list(args), env=kw.pop("env", self.env), **kw)
        self.procs.append(p)
        return p

    def module(self, module: str, *args: str, **kw) -> subprocess.Popen:
        """``python -m module args...`` with this interpreter."""
        return self.start(sys.executable, "-m", module, *args, **kw)

    def close(self) -> None:
        for p in self.procs:
            if p.poll() is None:
                p.terminate()
        for p in self.procs:
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait(timeout=10)


@pytest.fixture
def procs(ros_env: dict[str, str]):
    """Start child processes with :class:`Processes`; they are cleaned up after the test."""
    p = Processes(ros_env)
    yield p
    p.close()


@pytest.fixture
def figures(monkeypatch) -> list:
    """Every matplotlib Figure a tether_sim plot function saves during the test (then written as usual), so a
    test can check what was drawn (the artists' data), not only that a PNG exists."""
    from tether_sim.plots import figures as plots

    saved: list = []
    original = plots.save_figure

    def keep(fig, out):
        saved.append(fig)
        return original(fig, out)

    monkeypatch.setattr(plots, "save_figure", keep)
    return saved


def mesh_data(ax, index: int = 0):
    """The cell values of the ``index``-th pcolormesh of ``ax`` (masked cells as NaN)."""
    import numpy as np
    from matplotlib.collections import QuadMesh

    mesh = [c for c in ax.collections if isinstance(c, QuadMesh)][index]
    return np.ma.filled(np.ma.asarray(mesh.get_array(), dtype=float), np.nan)
