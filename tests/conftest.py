"""Fixtures shared by the tests."""

from __future__ import annotations

import os

# One OpenBLAS thread, set before numpy (and scipy) load their OpenBLAS: the tests solve
# hundreds of 3x3 and 4x4 Riccati equations (scipy.linalg.solve_discrete_are), and
# OpenBLAS's threaded triangular solve costs more waking its threads than the solve:
# 6 ms instead of 1 ms per equation on this 2-core machine, 20 ms while other work runs.
# No test reads anything large enough to gain from BLAS threads. A value already set wins.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np
import pytest


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20021)


@pytest.fixture(scope="session")
def htl_run():
    """The simulated HTL run, seed 1: simulated once per session, shared by every test
    that reads it (it is the suite's most expensive input: the tests that read it are
    end-to-end checks marked slow)."""
    from slipslide.sim import load_scenario, simulate

    return simulate(load_scenario("htl"), np.random.default_rng(1))


from hypothesis import settings  # noqa: E402

# Every run explores the same examples (no flaky seeds: a fresh clone's `python -m pytest`
# is what CI runs); HYPOTHESIS_PROFILE=explore draws new ones each run, to hunt (README,
# Development, lists what such hunts found and is not fixed yet).
settings.register_profile("ci", derandomize=True, deadline=None, print_blob=True)
settings.register_profile("explore", deadline=None, print_blob=True)
_env = __import__("os").environ
settings.load_profile(_env.get("HYPOTHESIS_PROFILE") or "ci")
