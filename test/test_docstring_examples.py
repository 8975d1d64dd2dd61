"""The worked examples in the core's docstrings run and give what they show."""

from __future__ import annotations

import doctest
import importlib

import pytest

MODULES = [
    "coop_kinematics",
    "coop_kinematics.robot",
    "coop_kinematics.model.robot",
    "coop_kinematics.model.robot_file",
    "coop_kinematics.model.expressions",
    "coop_kinematics.model.xml_reader",
    "coop_kinematics.kinematics.algebra",
    "coop_kinematics.kinematics.sweep",
    "coop_kinematics.kinematics.reference",
    "coop_kinematics.kinematics.symbolic",
    "coop_kinematics.kinematics.emit",
    "coop_kinematics.kinematics.evaluator",
    "coop_kinematics.kinematics.layout",
    "coop_kinematics.cooperation.relative",
    "coop_kinematics.cooperation.evaluator",
    "coop_kinematics.simulation",
    "coop_kinematics.rotation",
    "coop_kinematics.output_messages",
]


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name: str) -> None:
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.NORMALIZE_WHITESPACE)
    assert result.attempted > 0, f"{name} has no examples"
    assert result.failed == 0, f"{result.failed} example(s) of {name} failed (output above)"
