"""Parameter dataclasses: nested overrides for calibration probes."""

from __future__ import annotations

import pytest

from paddysim.physics.params import FloatShape, RidgeParams, SceneParams


def test_overrides_replace_nested_fields_and_keep_the_rest() -> None:
    base = SceneParams()
    new = base.with_overrides(
        {"ridge": {"yield_vertical": 0.001}, "robot": {"floats": {"collision": "primitives"}}}
    )
    assert new.ridge == RidgeParams(yield_vertical=0.001)
    assert new.robot.floats == FloatShape(collision="primitives")
    assert new.robot.mass == base.robot.mass and new.bed == base.bed
    assert base.with_overrides({}) == base


def test_unknown_override_names_the_field() -> None:
    with pytest.raises(ValueError, match=r"scene\.ridge: no parameter 'yeild'"):
        SceneParams().with_overrides({"ridge": {"yeild": 1.0}})
