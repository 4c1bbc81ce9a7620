"""``paddysim score --detector MODULE:FACTORY``: a user's own detector (issue 10 item 5)."""

from __future__ import annotations

import json
import os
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
    monkeypatch.chdir(tmp_path)  # found like `python -m` finds it: the current directory first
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


# -- the scorer stamps decisions itself (issue 19 item 4) ----------------------------------

#: Fires once at the first sample at or after 8.5 s with ``{kind}`` as its detection.
STAMPED = """
class _Det:
    def __init__(self):
        self.done = False

    def push(self, t, accel, gyro, u_m):
        if self.done or t < 8.5:
            return []
        self.done = True
        return [{kind}]

def make():
    return _Det()
"""


@pytest.mark.parametrize(
    ("kind", "message"),
    [  # back-dated: a decision made at 8.5 s stamped 12 s earlier
        ('{"t_collision_s": t - 12.5, "t_decision_s": t - 12.0}', "t_decision_s = -3.500 s"),
        # front-dated: the collision stamped after the decision
        ('{"t_collision_s": t + 2.0, "t_decision_s": t}', "t_collision_s = 10.500 s is later"),
        ('{"t_collision_s": t + 2.0}', "t_collision_s = 10.500 s is later"),
        # post-dated: a decision past the trace's end
        ('{"t_collision_s": 8.0, "t_decision_s": 99.0}', "t_decision_s = 99.000 s"),
        # a whole sample late is not "within half a sample"
        ('{"t_collision_s": 8.0, "t_decision_s": t + 0.05}', "within +-0.025 s"),
    ],
    ids=["back-dated", "front-dated", "front-dated-no-decision", "post-dated", "one-sample"],
)
def test_a_misdated_decision_exits_2_naming_trial_and_sample(
    trials, tmp_path, monkeypatch, capsys, kind, message
) -> None:
    name = f"misdated_{abs(hash(kind))}"
    _module(tmp_path, monkeypatch, name, STAMPED.replace("{kind}", kind))
    rc = main(["score", *trials, "--profile", "synthetic", "--detector", f"{name}:make"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1, err
    assert "on trial trial0, sample 170:" in err[0] and message in err[0], err  # 8.5 s / 0.05 s


def test_the_scorer_stamps_the_decision_time(trials, tmp_path, monkeypatch, capsys) -> None:
    """No t_decision_s, or one within half a sample: the decision is the sample's time."""
    for k, kind in enumerate(
        ['{"t_collision_s": 8.0}', '{"t_collision_s": 8.0, "t_decision_s": t + 0.02}']
    ):
        name = f"stamped_{k}"
        _module(tmp_path, monkeypatch, name, STAMPED.replace("{kind}", kind))
        rc = main(["score", *trials, "--profile", "synthetic", "--detector", f"{name}:make",
                   "--json"])  # fmt: skip
        by = {m["method"]: m for m in json.loads(capsys.readouterr().out)["methods"]}
        s = by[f"{name}:make"]
        assert rc == 0 and s["detection_rate"] == 1.0
        assert s["latency_max_s"] == pytest.approx(1.5)  # decided at 8.5 s, contact 7.0 s
        assert s["latency_median_s"] == pytest.approx(1.0)


@pytest.mark.parametrize(
    ("where", "code", "message"),
    [
        ("push", "0", "push raised SystemExit(0) at t = 5.05 s"),
        ("push", "'bye'", "push raised SystemExit('bye')"),
        ("factory", "0", "the factory raised SystemExit(0)"),
        ("import", "3", "cannot import"),
    ],
)
def test_a_plugin_raising_systemexit_exits_2(
    trials, tmp_path, monkeypatch, capsys, where, code, message
) -> None:
    """SystemExit(0) from a plug-in must not pass a CI check: exit 2, one line."""
    raise_it = f"raise SystemExit({code})"
    source = {
        "push": f"class R:\n    def push(self, t, a, g, u):\n        if t > 5:\n"
        f"            {raise_it}\n        return []\ndef make():\n    return R()\n",
        "factory": f"def make():\n    {raise_it}\n",
        "import": f"{raise_it}\n",
    }[where]
    name = f"quitter_{where}_{abs(hash(code))}"
    _module(tmp_path, monkeypatch, name, source)
    argv = ["score", *trials, "--profile", "synthetic", "--detector", f"{name}:make"]
    rc = main([*argv, "--min-detection-rate", "0"])
    captured = capsys.readouterr()
    err = captured.err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and message in err[0], err
    assert where == "import" or "on trial trial0" in err[0]
    assert captured.out == ""


def test_a_keyboard_interrupt_stays_an_interrupt(trials, tmp_path, monkeypatch, capsys) -> None:
    src = "class R:\n    def push(self, t, a, g, u):\n        raise KeyboardInterrupt\n"
    _module(tmp_path, monkeypatch, "interrupted", src + "def make():\n    return R()\n")
    rc = main(["score", *trials, "--profile", "synthetic", "--detector", "interrupted:make"])
    assert rc == 130 and capsys.readouterr().err.strip() == "paddysim: interrupted"


#: Prints at import, in the factory and in push; fires like GOOD.
PRINTING = """
print("hello from import")

class _Det:
    def __init__(self):
        self.done = False

    def push(self, t, accel, gyro, u_m):
        print("push", t)
        if not self.done and t >= 8.5:
            self.done = True
            return [{"t_collision_s": 8.0, "t_decision_s": t}]
        return []

def make():
    print("new detector")
    return _Det()
"""


@pytest.mark.parametrize("workers", ["1", "2"])
def test_json_stays_valid_with_a_printing_plugin(
    trials, tmp_path, monkeypatch, capsys, workers
) -> None:
    _module(tmp_path, monkeypatch, f"printer{workers}", PRINTING)
    rc = main(["score", *trials, "--profile", "synthetic", "--detector", f"printer{workers}:make",
               "--json", "--workers", workers])  # fmt: skip
    captured = capsys.readouterr()
    out = json.loads(captured.out)  # nothing but the JSON object on stdout
    assert rc == 0 and out["methods"][0]["detection_rate"] == 1.0
    assert "hello from import" in captured.err  # the plug-in's output went to stderr
    if workers == "1":
        assert "new detector" in captured.err and "push 8.5" in captured.err


#: Records the process it runs in (one line per trial) next to its module.
PID_RECORDING = """
import os
from pathlib import Path

LOG = Path(__file__).with_suffix(".pids")

class _Det:
    def __init__(self):
        self.done = False

    def push(self, t, accel, gyro, u_m):
        if not self.done and t >= 8.5:
            self.done = True
            return [{"t_collision_s": t - 0.5}]
        return []

def make():
    with LOG.open("a") as f:
        f.write(f"{os.getpid()}\\n")
    return _Det()
"""


@pytest.mark.heavy
def test_workers_score_a_plugin_in_processes_with_the_same_numbers(
    trials, tmp_path, monkeypatch, capsys
) -> None:
    _module(tmp_path, monkeypatch, "piddet", PID_RECORDING)
    argv = ["score", *trials, "--profile", "synthetic", "--method", "cusum",
            "--detector", "piddet:make", "--json"]  # fmt: skip
    outs = []
    for workers in ("1", "2"):
        (tmp_path / "piddet.pids").unlink(missing_ok=True)
        assert main([*argv, "--workers", workers]) == 0
        outs.append(json.loads(capsys.readouterr().out))
        pids = (tmp_path / "piddet.pids").read_text().split()
        assert len(pids) == 3  # one detector per trial
        in_main = {int(p) for p in pids} == {os.getpid()}
        assert in_main == (workers == "1"), pids  # --workers 2: in worker processes
    assert outs[0]["methods"] == outs[1]["methods"]
    assert [m["method"] for m in outs[0]["methods"]] == ["cusum", "piddet:make"]


def test_workers_need_a_plugin_spec(trials) -> None:
    """The API: a plug-in given only as a loaded factory cannot go to worker processes."""
    from paddysim.evaluation.runs import RunSpec, score_files, trial_file

    files = [trial_file(f) for f in trials]
    run = RunSpec(method="mine", mode="online", factory=lambda: None)
    with pytest.raises(ValueError, match="MODULE:FACTORY"):
        score_files(files, [run], workers=2)
