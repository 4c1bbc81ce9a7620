"""``paddysim score --detector MODULE:FACTORY``: a user's own detector (issue 10 item 5)."""

from __future__ import annotations

import json
import shutil
import sys
import textwrap
from pathlib import Path

import pytest

from _trial_files import write_clear_set
from detector.io import read_trace
from paddysim.cli import main

EXAMPLE = Path(__file__).resolve().parents[1] / "experiments" / "example_detector.py"

#: Fires once, at the first sample at or after 8.5 s, dating the collision at 8.0 s.
GOOD = """
class _Det:
    def __init__(self):
        self.done = False
        self.calls = 0

    def push(self, t, accel, gyro, u_m):
        assert accel.shape == (3,) and gyro.shape == (3,) and isinstance(u_m, float)
        self.calls += 1
        if not self.done and t >= 8.5:
            self.done = True
            return [{kind}]
        return []

made = []

def make():
    made.append(_Det())
    return made[-1]
"""


@pytest.fixture(scope="module")
def trials(tmp_path_factory):
    return write_clear_set(tmp_path_factory.mktemp("plugin"))


def _module(tmp_path: Path, monkeypatch, name: str, source: str) -> None:
    (tmp_path / f"{name}.py").write_text(textwrap.dedent(source))
    monkeypatch.chdir(tmp_path)  # found like `python -m` finds it: the cwd on sys.path
    monkeypatch.delitem(sys.modules, name, raising=False)


@pytest.mark.parametrize(
    "kind",
    [
        '{"t_collision_s": 8.0, "t_decision_s": t}',
        "type('D', (), {'t_collision_s': 8.0, 't_decision_s': t})()",
    ],
    ids=["dict", "object"],
)
def test_a_plugin_is_scored(trials, tmp_path, monkeypatch, capsys, kind) -> None:
    name = f"userdet_{'dict' if kind.startswith('{') else 'obj'}"
    _module(tmp_path, monkeypatch, name, GOOD.replace("{kind}", kind))
    spec = f"{name}:make"
    rc = main(["score", *trials, "--method", "paper", "--profile", "synthetic",
               "--detector", spec, "--json"])  # fmt: skip
    out = json.loads(capsys.readouterr().out)
    assert rc == 0
    by = {m["method"]: m for m in out["methods"]}
    assert set(by) == {"paper", spec}
    s = by[spec]
    # trial0 (contact 8.0): hit, error 0; trial1 (contact 7.0): 8.0 is the window's edge
    # (+1.0 s), a hit; trial2 (no contact): a false alarm.
    assert s["detection_rate"] == 1.0 and s["false_alarms"] == 1 and s["n_trials"] == 3
    assert s["abs_error_median_s"] == pytest.approx(0.5)
    assert s["latency_max_s"] == pytest.approx(1.5)
    assert s["latency_median_s"] == pytest.approx(1.0)
    made = sys.modules[name].made
    assert len(made) == 3  # one fresh detector per trial
    n = [read_trace(f).n for f in trials]
    assert [d.calls for d in made] == n  # every sample of each trace


@pytest.mark.parametrize(
    ("spec", "source", "message"),
    [
        ("nosuchmodule_xyz:make", None, "cannot import nosuchmodule_xyz"),
        ("brokenimp:make", "import nosuchthing_abc\n", "cannot import brokenimp"),
        ("nofactory:make", "x = 1\n", "has no 'make'"),
        ("nocolon", None, "expected MODULE:FACTORY"),
        ("raiser:make", "def make():\n    return R()\nclass R:\n    def push(self, t, a, g, u):\n"
         "        if t > 5:\n            raise RuntimeError('boom')\n        return []\n",
         "on trial trial0: push raised RuntimeError at t = 5.05 s: boom"),
        ("badfactory:make", "def make():\n    raise OSError('no model file')\n",
         "factory raised OSError"),
        ("badresult:make", "class R:\n    def push(self, t, a, g, u):\n        return [{'t': 1}]\n"
         "def make():\n    return R()\n", "no numeric t_collision_s"),
    ],
)  # fmt: skip
def test_a_broken_plugin_exits_2(trials, tmp_path, monkeypatch, capsys, spec, source, message):
    if source is not None:
        _module(tmp_path, monkeypatch, spec.split(":")[0], source)
    rc = main(["score", *trials, "--profile", "synthetic", "--detector", spec])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and message in err[0], err


def test_the_example_detector_runs(trials, tmp_path, monkeypatch, capsys) -> None:
    shutil.copy(EXAMPLE, tmp_path / "example_detector.py")
    monkeypatch.chdir(tmp_path)
    monkeypatch.delitem(sys.modules, "example_detector", raising=False)
    rc = main(["score", *trials, "--detector", "example_detector:make", "--json",
               "--min-detection-rate", "0"])  # fmt: skip
    out = json.loads(capsys.readouterr().out)
    assert rc == 0
    (entry,) = [m for m in out["methods"] if m["method"] == "example_detector:make"]
    assert entry["n_trials"] == 3 and entry["mode"] == "online"
