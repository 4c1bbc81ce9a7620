"""A plug-in cannot hang, flood or silently end ``paddysim score`` (issue 28): a time
limit per trial, an output cap, ``os._exit`` and a dead worker are exit 2 naming the
trial, and a detection's times must be real numbers."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from _trial_files import write_clear_set
from paddysim.cli import main
from paddysim.evaluation.plugin import OUTPUT_CAP_BYTES
from test_plugin import _module

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def trials(tmp_path_factory):
    return write_clear_set(tmp_path_factory.mktemp("limits"))


def _err_line(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert "Traceback" not in err[0] and "internal error" not in err[0], err
    return err[0]


def _plugin(body: str) -> str:
    return f"""
import os, sys, time

class _Det:
    def push(self, t, accel, gyro, u_m):
{body}
        return []

def make():
    return _Det()
"""


def _score(trials, name: str, *extra: str) -> list[str]:
    return ["score", *trials, "--profile", "synthetic", "--detector", f"{name}:make", *extra]


@pytest.mark.heavy
def test_a_sleeping_plugin_is_stopped_at_the_time_limit(trials, tmp_path, monkeypatch, capsys):
    _module(tmp_path, monkeypatch, "sleeper", _plugin("        time.sleep(30)"))
    started = time.monotonic()
    assert main(_score(trials, "sleeper", "--plugin-time-limit", "0.5")) == 2
    assert time.monotonic() - started < 20.0
    line = _err_line(capsys)
    assert "on trial trial0: over the time limit of 0.5 s per trial" in line


@pytest.mark.heavy
def test_a_slow_plugin_in_a_worker_is_stopped_naming_the_trial(
    trials, tmp_path, monkeypatch, capsys
):
    _module(tmp_path, monkeypatch, "sleeper2", _plugin("        time.sleep(30)"))
    argv = _score(trials, "sleeper2", "--plugin-time-limit", "0.5", "--workers", "2")
    assert main(argv) == 2
    assert "over the time limit of 0.5 s per trial" in _err_line(capsys)


def test_the_time_limit_catches_a_plugin_that_swallows_exceptions(
    trials, tmp_path, monkeypatch, capsys
):
    body = "        try:\n            time.sleep(30)\n        except Exception:\n            pass"
    _module(tmp_path, monkeypatch, "swallow", _plugin(body))
    assert main(_score(trials, "swallow", "--plugin-time-limit", "0.3")) == 2
    assert "over the time limit" in _err_line(capsys)


@pytest.mark.parametrize("workers", ["1", "2"])
def test_os_exit_in_push_is_exit_2_naming_the_trial(trials, tmp_path, monkeypatch, capsys, workers):
    name = f"quitter{workers}"
    _module(tmp_path, monkeypatch, name, _plugin("        os._exit(0)"))
    assert main(_score(trials, name, "--json", "--workers", workers)) == 2
    line = _err_line(capsys)
    assert "on trial trial0: the plug-in called os._exit(0)" in line
    assert capsys.readouterr().out == ""


def test_a_plugin_that_kills_its_worker_is_exit_2_naming_a_trial(
    trials, tmp_path, monkeypatch, capsys
):
    _module(tmp_path, monkeypatch, "killer", _plugin("        os.kill(os.getpid(), 9)"))
    assert main(_score(trials, "killer", "--workers", "2")) == 2
    line = _err_line(capsys)
    assert "a scoring worker process died while scoring trial trial" in line


@pytest.mark.heavy
def test_a_plugin_that_kills_the_scorer_never_exits_0(trials, tmp_path) -> None:
    (tmp_path / "killer1.py").write_text(_plugin("        os.kill(os.getpid(), 9)"))
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src")}
    cmd = [sys.executable, "-m", "paddysim", *_score(trials, "killer1", "--json")]
    done = subprocess.run(cmd, cwd=tmp_path, env=env, capture_output=True, timeout=120)
    assert done.returncode != 0 and done.stdout == b""


def test_a_flooding_plugin_is_capped(trials, tmp_path, monkeypatch, capsys) -> None:
    _module(tmp_path, monkeypatch, "flood", _plugin("        print('x' * 10_000)"))
    assert main(_score(trials, "flood", "--json")) == 0
    captured = capsys.readouterr()
    json.loads(captured.out)
    assert captured.err.count("further output on this trial is dropped") == 3
    assert len(captured.err.encode()) < 3 * (OUTPUT_CAP_BYTES + 200)


@pytest.mark.parametrize(
    ("value", "shown"),
    [('"6.0"', "str '6.0'"), ("True", "bool True"), ("None", "NoneType None")],
)
def test_a_detection_time_must_be_a_real_number(
    trials, tmp_path, monkeypatch, capsys, value, shown
):
    name = f"typed{abs(hash(value)) % 10_000}"
    body = f"        if t >= 8.5:\n            return [{{'t_collision_s': {value}}}]"
    _module(tmp_path, monkeypatch, name, _plugin(body))
    assert main(_score(trials, name)) == 2
    line = _err_line(capsys)
    assert f"no numeric t_collision_s (got {shown}; a time is a real number of s)" in line


def test_numpy_times_are_real_numbers(trials, tmp_path, monkeypatch, capsys) -> None:
    body = "        import numpy as np\n        if 8.5 <= t < 8.55:\n"
    body += "            return [{'t_collision_s': np.float32(8.0)}]"
    _module(tmp_path, monkeypatch, "npdet", _plugin(body))
    assert main(_score(trials, "npdet", "--json")) == 0
    assert json.loads(capsys.readouterr().out)["methods"][0]["detection_rate"] == 1.0
