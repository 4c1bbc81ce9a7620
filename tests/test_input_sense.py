"""Inputs checked for sense (issue 28): the accelerometer's unit and the mounting (gravity's
magnitude and axis at rest), a dead accelerometer and the motor command's range are
warned about or refused with the reason; a valid recording gets none of these."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from detector.trace import STANDARD_GRAVITY
from paddysim.cli import main
from test_readers import synthetic_trace, write_csv


def _detect_json(path, capsys) -> dict:
    assert main(["detect", str(path), "--json"]) == 0
    return json.loads(capsys.readouterr().out)


@pytest.fixture
def trace(rng):
    return synthetic_trace(rng)


def test_a_valid_recording_has_no_plausibility_warning(trace, tmp_path, capsys) -> None:
    path = tmp_path / "ok.csv"
    write_csv(path, trace)
    warnings = _detect_json(path, capsys)["warnings"]
    assert not [w for w in warnings if "at rest" in w or "u_m" in w], warnings


def test_g_labelled_as_m_per_s2_is_warned(trace, tmp_path, capsys) -> None:
    path = tmp_path / "g_as_ms2.csv"
    write_csv(path, replace(trace, accel=trace.accel / STANDARD_GRAVITY), accel_unit="m/s^2")
    warnings = _detect_json(path, capsys)["warnings"]
    assert any("not about 1 g: values in g labelled m/s^2?" in w for w in warnings), warnings


def test_m_per_s2_labelled_as_g_is_warned(trace, tmp_path, capsys) -> None:
    path = tmp_path / "ms2_as_g.csv"
    write_csv(path, replace(trace, accel=trace.accel * STANDARD_GRAVITY))  # written as g
    warnings = _detect_json(path, capsys)["warnings"]
    assert any("values in m/s^2 labelled g?" in w for w in warnings), warnings


def test_gravity_on_x_is_a_mounting_warning(trace, tmp_path, capsys) -> None:
    path = tmp_path / "x_up.csv"
    write_csv(path, replace(trace, accel=trace.accel[:, ::-1].copy()))
    warnings = _detect_json(path, capsys)["warnings"]
    assert any("gravity at rest lies along the robot's X axis" in w for w in warnings), warnings


def test_a_motor_command_in_percent_is_warned(trace, tmp_path, capsys) -> None:
    path = tmp_path / "percent.csv"
    write_csv(path, replace(trace, motor=trace.motor * 100.0))
    warnings = _detect_json(path, capsys)["warnings"]
    assert any("u_m spans 0 to 100, outside [-1, 1]" in w for w in warnings), warnings


def test_a_dead_accelerometer_is_refused(trace, tmp_path, capsys) -> None:
    path = tmp_path / "dead.csv"
    write_csv(path, replace(trace, accel=np.zeros_like(trace.accel)))
    before = path.read_bytes()
    assert main(["detect", str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "zero on every axis in every sample" in err[0], err
    assert path.read_bytes() == before
