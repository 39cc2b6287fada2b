"""Fixtures of the description tests; the helpers are in description_helpers.py."""

import numpy as np
import pytest

import description_helpers


@pytest.fixture
def rng():
    return np.random.default_rng(description_helpers.SEED)


@pytest.fixture(scope='module')
def cases():
    """The default robot and random robots with reachable states (description_helpers)."""
    return description_helpers.random_cases()
