"""``paddysim score --labels labels.csv`` (issue 27 item 2): labelled recordings, real or
simulated, scored with the same tables, budgets and plug-ins as simulated trials."""

from __future__ import annotations

import csv
import json
import sys
import textwrap
from pathlib import Path

import pytest

from _bags import write_bag
from _trial_files import write_clear_set
from detector.io import read_trace
from paddysim.cli import main
from paddysim.trial.mcap_file import read_trial_metadata

#: Keys of a method's scores that need the simulator's ground truth beyond the labels
#: (the stranding rule's firing time): left out of labelled runs.
GROUND_TRUTH_ONLY = {"risk_lead_median_s", "risk_lead_min_s"}


@pytest.fixture(scope="module")
def trials(tmp_path_factory):
    return [Path(p) for p in write_clear_set(tmp_path_factory.mktemp("labels"))]


def _write_labels(path: Path, rows: list[dict]) -> Path:
    with path.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    return path


def _labels_from_metadata(path: Path, trials: list[Path]) -> Path:
    rows = []
    for t in trials:
        meta = read_trial_metadata(t)
        summary = meta["summary"]
        t_c = summary["t_contact_s"]
        rows.append(
            {
                "recording": str(t),
                "t_contact_s": "none" if t_c is None else repr(t_c),
                "stranded": str(bool(summary["stranded"])).lower(),
                "height_mm": summary["height_mm"],
            }
        )
    return _write_labels(path, rows)


def _score(capsys, *argv: str) -> tuple[int, dict]:
    rc = main(["score", *argv, "--profile", "synthetic", "--json"])
    return rc, json.loads(capsys.readouterr().out)


def _comparable(methods: list[dict]) -> list[dict]:
    return [{k: v for k, v in m.items() if k not in GROUND_TRUTH_ONLY} for m in methods]


@pytest.mark.parametrize("mode", ["offline", "online"])
def test_labels_give_the_numbers_of_the_simulator_metadata(trials, tmp_path, capsys, mode):
    labels = _labels_from_metadata(tmp_path / "labels.csv", trials)
    files = [str(t) for t in trials]
    methods = "paper" if mode == "offline" else "logistic,cusum"
    rc_sim, sim = _score(capsys, *files, "--method", methods, "--mode", mode)
    rc_lab, lab = _score(
        capsys, *files, "--labels", str(labels), "--method", methods, "--mode", mode
    )
    assert rc_sim == rc_lab == 0
    assert _comparable(lab["methods"]) == _comparable(sim["methods"])
    assert lab["trials"] == sim["trials"] == len(trials)
    assert lab["estimation"] is None  # the force estimate needs the simulator's truth


def test_labels_alone_score_every_labelled_recording(trials, tmp_path, capsys) -> None:
    labels = _labels_from_metadata(tmp_path / "labels.csv", trials)
    rc, out = _score(capsys, "--labels", str(labels))
    assert rc == 0 and out["trials"] == len(trials)


def test_a_labelled_rosbag_scores_like_its_trial(trials, tmp_path, capsys) -> None:
    """A robot's bag (no paddysim metadata, epoch stamps, /cmd_vel) with a label."""
    trial = trials[0]
    bag = write_bag(tmp_path / "run1", read_trace(trial), storage="mcap")
    t_c = read_trial_metadata(trial)["summary"]["t_contact_s"]
    labels = _write_labels(
        tmp_path / "robot.csv", [{"recording": "run1", "t_contact_s": t_c, "stranded": ""}]
    )
    assert main(["score", str(bag)]) == 2  # no simulator metadata without labels
    capsys.readouterr()
    rc_sim, sim = _score(capsys, str(trial))
    rc_bag, got = _score(capsys, str(bag), "--labels", str(labels))
    assert rc_sim == rc_bag == 0
    keys = ("detection_rate", "false_alarms", "abs_error_median_s", "latency_median_s")
    assert [got["methods"][0][k] for k in keys] == [sim["methods"][0][k] for k in keys]


def test_labelled_runs_take_budgets_and_plugins(trials, tmp_path, capsys, monkeypatch):
    labels = _labels_from_metadata(tmp_path / "labels.csv", trials)
    (tmp_path / "late_det.py").write_text(
        textwrap.dedent(
            """
            class D:
                def push(self, t, accel, gyro, u_m):
                    late = abs(t - 20.0) < 1e-6
                    return [{"t_collision_s": 20.0, "t_decision_s": t}] if late else []
            def make():
                return D()
            """
        )
    )
    monkeypatch.chdir(tmp_path)
    monkeypatch.delitem(sys.modules, "late_det", raising=False)
    budget = tmp_path / "b.toml"
    budget.write_text('["late_det:make"]\nmin_detection_rate = 0.5\n')
    rc, out = _score(capsys, "--labels", str(labels), "--budget", str(budget))
    assert rc == 1
    assert out["misses"][0]["method"] == "late_det:make"
    assert out["misses"][0]["metric"] == "detection_rate"


@pytest.mark.parametrize(
    ("content", "message"),
    [
        ("file,t\nx,1\n", "no recording, t_contact_s column"),
        ("recording,t_contact_s\ntrial0.mcap,soon\n", "line 2: t_contact_s 'soon'"),
        ("recording,t_contact_s\ntrial0.mcap,-1\n", "line 2: t_contact_s must be"),
        ("recording,t_contact_s,stranded\ntrial0.mcap,8,maybe\n", "line 2: stranded 'maybe'"),
        ("recording,t_contact_s\ntrial0.mcap,8\ntrial0.mcap,8\n", "labelled twice"),
        ("recording,t_contact_s\nnothere.mcap,8\n", "nothere.mcap: no such file"),
        ("recording,t_contact_s\n", "no labelled recordings"),
    ],
)
def test_bad_labels_exit_2_in_one_line(trials, tmp_path, capsys, content, message) -> None:
    labels = trials[0].parent / "bad_labels.csv"
    labels.write_text(content)
    assert main(["score", "--labels", str(labels)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0], err


def test_an_unlabelled_input_exits_2_naming_it(trials, tmp_path, capsys) -> None:
    labels = _write_labels(
        tmp_path / "one.csv", [{"recording": str(trials[0]), "t_contact_s": "8.0"}]
    )
    assert main(["score", str(trials[1]), "--labels", str(labels)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and trials[1].name in err[0] and "one.csv" in err[0]


def test_a_labelled_bag_without_the_imu_topic_names_file_and_topic(
    trials, tmp_path, capsys
) -> None:
    bag = write_bag(tmp_path / "run2", read_trace(trials[0]))
    labels = _write_labels(tmp_path / "l.csv", [{"recording": "run2", "t_contact_s": "8"}])
    argv = ["score", "--labels", str(labels), "--imu-topic", "/imu"]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "run2" in err[0] and "'/imu'" in err[0]
    assert bag.is_dir()
