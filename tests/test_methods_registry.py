"""conventions.METHODS and the method registry name the same methods."""

from __future__ import annotations

import pytest

import manylights as ml
from manylights import conventions, methods


def test_every_listed_method_is_reachable():
    assert conventions.METHODS[0] == "brute"
    assert set(conventions.METHODS) - {"brute"} == set(methods.MODULES)
    for name in methods.MODULES:
        m = methods.get(name)
        assert m.name == name and callable(m.run)


def test_unknown_method_lists_valid_ones():
    gb = ml.GBuffer([[[0.0, 0, 0]]], [[[0.0, 0, 1]]], [[0]], (0, 0, 1))
    lights = ml.Lights([[0, 0, 1, 1]], [[1, 1, 1]])
    mats = ml.Materials([[0] * 3], [[1] * 3], [[0] * 3], [1])
    with pytest.raises(ValueError, match="expected one of " + ", ".join(conventions.METHODS)):
        ml.shade(gb, lights, mats, method="photon-mapping")
