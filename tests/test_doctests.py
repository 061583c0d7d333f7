"""The core's docstring examples run and say what the code does."""

from __future__ import annotations

import doctest
import importlib

import pytest

MODULES = ["symbolic.derivation", "symbolic.regressor", "symbolic.simplify", "symbolic.kinematics", "symbolic.canonical_order",
           "model.expressions", "numeric.simulation", "numeric.identification", "output.answer_size"]


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name: str) -> None:
    module = importlib.import_module(f"lagrangelab.core.{name}")
    result = doctest.testmod(module, optionflags=doctest.NORMALIZE_WHITESPACE)
    assert result.attempted > 0, f"{name} has no examples"
    assert result.failed == 0
