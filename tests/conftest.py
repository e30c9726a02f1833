"""Shared test settings: loud floating-point errors, the checkout on sys.path."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pytest


@pytest.fixture(autouse=True)
def _loud_floating_point() -> Iterator[None]:
    """A hidden 0/0, overflow or invalid operation fails the test (underflow to 0 is fine)."""
    old = np.seterr(divide="raise", over="raise", invalid="raise", under="ignore")
    yield
    np.seterr(**old)
