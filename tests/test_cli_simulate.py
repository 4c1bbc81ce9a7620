"""`paddysim simulate`: JSON output, the MCAP it writes, and one-line errors for bad input."""

from __future__ import annotations

import json

import pytest
from mcap.reader import make_reader

from paddysim.cli import main

pytestmark = pytest.mark.sim  # every test here steps MuJoCo or uses a fixture that does

KEYS = {"height_mm", "seed", "t_contact_s", "stranded", "cleared", "duration_s", "wall_s", "file"}


def test_simulate_json_and_file(tmp_path, capsys) -> None:
    out = tmp_path / "trial.mcap"
    rc = main(
        [
            "simulate",
            "--height",
            "40",
            "--seed",
            "2",
            "--duration",
            "7",
            "--out",
            str(out),
            "--json",
        ]
    )
    assert rc == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert len(lines) == 1
    record = json.loads(lines[0])
    assert KEYS <= record.keys()
    assert record["height_mm"] == 40.0 and record["seed"] == 2
    assert record["t_contact_s"] is not None and 2.0 < record["t_contact_s"] < 7.0
    assert record["file"] == str(out) and out.stat().st_size > 0
    with out.open("rb") as f:
        topics = {ch.topic for ch in make_reader(f).get_summary().channels.values()}
    assert {"/imu", "/motor/command", "/ground_truth/odom", "/ground_truth/ridge_wrench"} <= topics
    assert [p.name for p in tmp_path.iterdir()] == ["trial.mcap"]


def test_simulate_human_summary(tmp_path, capsys) -> None:
    out = tmp_path / "flat.mcap"
    assert main(["simulate", "--height", "0", "--duration", "3", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "no contact" in text and str(out) in text


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--height", "-5"], "--height must be between 0 and 100 mm"),
        (["--height", "500"], "--height must be between 0 and 100 mm"),
        (["--height", "30", "--duration", "0"], "--duration"),
        (["--height", "30", "--orientation", "diagonal"], "invalid choice"),
        (["--height", "abc"], "invalid float value"),
    ],
)
def test_bad_values_exit_2_with_one_line(tmp_path, capsys, argv, message) -> None:
    out = tmp_path / "x.mcap"
    assert main(["simulate", *argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0] and "Traceback" not in err[0]
    assert list(tmp_path.iterdir()) == []


def test_missing_required_option_exits_2(capsys) -> None:
    assert main(["simulate", "--height", "30"]) == 2
    assert "--out" in capsys.readouterr().err


@pytest.mark.parametrize("where", ["missing_dir", "is_file", "proc"])
def test_unwritable_output_exit_2_no_partial_file(tmp_path, capsys, where) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("keep me")
    target = {
        "missing_dir": tmp_path / "nope" / "x.mcap",
        "is_file": blocker / "x.mcap",
        "proc": "/proc/paddysim-test.mcap",
    }[where]
    rc = main(["simulate", "--height", "30", "--duration", "2", "--out", str(target)])
    assert rc == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("paddysim: error: --out")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file"]
    assert blocker.read_text() == "keep me"


def test_existing_output_is_replaced_atomically(tmp_path) -> None:
    out = tmp_path / "t.mcap"
    out.write_bytes(b"old")
    assert main(["simulate", "--height", "0", "--duration", "2", "--out", str(out)]) == 0
    assert out.read_bytes()[:8] != b"old" and sorted(p.name for p in tmp_path.iterdir()) == [
        "t.mcap"
    ]


def _imu_payloads(path) -> list[bytes]:
    with path.open("rb") as f:
        return [m.data for _s, _c, m in make_reader(f).iter_messages(topics=["/imu"])]


def test_same_seed_gives_identical_imu_payloads(tmp_path) -> None:
    runs = {}
    for name, seed in (("a", 4), ("b", 4), ("c", 5)):
        out = tmp_path / f"{name}.mcap"
        assert (
            main(
                [
                    "simulate",
                    "--height",
                    "40",
                    "--seed",
                    str(seed),
                    "--duration",
                    "3",
                    "--out",
                    str(out),
                ]
            )
            == 0
        )
        runs[name] = _imu_payloads(out)
    assert len(runs["a"]) == 60
    assert runs["a"] == runs["b"]
    assert runs["a"] != runs["c"]


def test_simulate_perturb_records_the_draws(tmp_path, capsys) -> None:
    from paddysim.physics.params import PerturbationRanges
    from paddysim.physics.perturbation import draw_perturbation
    from paddysim.trial.mcap_file import read_trial_metadata

    out = tmp_path / "p.mcap"
    argv = ["simulate", "--height", "0", "--seed", "4", "--duration", "1", "--out", str(out)]
    assert main([*argv, "--perturb", "--json"]) == 0
    record = json.loads(capsys.readouterr().out)
    drawn = draw_perturbation(PerturbationRanges(), 4).to_dict()
    assert json.loads(record["perturbation"]) == drawn
    assert read_trial_metadata(out)["parameters"]["perturbation"] == drawn
    assert main([*argv, "--json"]) == 0  # without the flag: nominal physics
    assert json.loads(capsys.readouterr().out)["perturbation"] == ""
