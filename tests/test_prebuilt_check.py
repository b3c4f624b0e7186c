"""The one check of "a prebuilt object or the options to build it" (_validate.check_prebuilt),
used by unicycle_mpc.stabilize, pathfollow.follow and formation.simulate."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from thesislib._validate import check_prebuilt, same_option


@dataclasses.dataclass(frozen=True)
class _Design:
    weight: float = 1.0


@dataclasses.dataclass
class _Arrays:
    weights: np.ndarray = dataclasses.field(default_factory=lambda: np.ones(3))


@pytest.mark.parametrize(("built", "value", "same"), [
    (None, None, True), (None, 0.0, False), (0.0, None, False),
    ("fatrop", "fatrop", True), ("fatrop", "ipopt", False), (True, True, True), (True, False, False),
    (0.1, 0.1 + 1e-15, True), (0.1, 0.1 + 1e-9, False),
    ((1.0, 2.0), np.array([1.0, 2.0]), True), ((1.0, 2.0), (1.0, 2.0, 3.0), False),
    (True, 1, False), (1.0, True, False),
    (_Design(), _Design(), True), (_Design(), _Design(2.0), False),
    (_Design(), _Design(1.0 + 1e-15), True), (_Arrays(), _Arrays(), True),
])
def test_same_option(built, value, same):
    assert same_option(built, value) is same


def test_check_prebuilt_names_the_option_and_both_values():
    check_prebuilt({"delta": 0.1}, {"delta": 0.1, "Tp": 3.2}, "optimizer")
    with pytest.raises(ValueError, match=r"delta=0\.2 contradicts the prebuilt optimizer, built "
                                         r"with delta=0\.1"):
        check_prebuilt({"delta": 0.2}, {"delta": 0.1}, "optimizer")
    with pytest.raises(ValueError, match="'horizon' is not an option the prebuilt controller"):
        check_prebuilt({"horizon": 3}, {"delta": 0.1}, "controller")
