"""Shared test configuration. Fixtures that one stage's tests need live in that stage's tests."""
import os

import numpy as np
import pytest

# Matplotlib must never try to open a window in tests.
os.environ.setdefault("MPLBACKEND", "Agg")


@pytest.fixture
def rng() -> np.random.Generator:
    """A seeded generator, so a failing test fails the same way again."""
    return np.random.default_rng(20110420)
