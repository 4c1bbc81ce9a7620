"""Nothing passes silently and nothing is destroyed: each bad input of the hostile-tester
list gets exit 2 (or a counted skip) with one line naming the file and the problem, and
the inputs and earlier outputs are intact afterwards."""

from __future__ import annotations

import errno
import json
import re
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import _corrupt
from _trial_files import write_synthetic_trial
from detector.fileio import new_directory
from paddysim.cli import main
from paddysim.sweep import plan as sweep_plan
from paddysim.sweep.directory import MANIFEST_FILE, file_is_complete
from paddysim.sweep.manifest import ManifestRow, read_manifest, write_manifest
from paddysim.sweep.run import SweepResult
from paddysim.trial.mcap_file import read_trial_metadata
from paddysim.trial.results import TrialSummary

ROOT = Path(__file__).resolve().parents[1]
#: The scored set: (contact time s or None, height mm), as in test_scoring.
TRIALS = ((8.0, 50.0), (7.0, 40.0), (None, 0.0))
#: Damage applied to a trial file, by name.
DAMAGE = {
    "zeroed zstd chunk": _corrupt.zeroed_chunk,
    "bit flip in a chunk": _corrupt.flipped_in_chunk,
    "bit flip in the middle": lambda d: _corrupt.flipped(d, len(d) // 2),
    "bit flip in the metadata": _corrupt.flipped_in_metadata,
    "truncated": _corrupt.truncated,
}


def _err_line(capsys) -> str:
    """The one stderr line of a refused command (fails if there are more)."""
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert "Traceback" not in err[0] and "internal error" not in err[0], err
    return err[0]


def _snapshot(directory: Path) -> dict[str, bytes]:
    files = [p for p in directory.rglob("*") if p.is_file()]
    return {str(p.relative_to(directory)): p.read_bytes() for p in files}


@pytest.fixture(scope="module")
def sweep_dir(tmp_path_factory) -> Path:
    """A sweep directory of three synthetic trials (manifest + trial MCAPs)."""
    d = tmp_path_factory.mktemp("bad") / "sweep"
    (d / sweep_plan.TRIALS_DIR).mkdir(parents=True)
    rng = np.random.default_rng(42)
    rows = []
    for k, (t_c, h) in enumerate(TRIALS):
        tid = f"h{h:03.0f}_t{k + 1:02d}"
        rel = f"{sweep_plan.TRIALS_DIR}/{tid}.mcap"
        write_synthetic_trial(d / rel, rng, t_c, h)
        rows.append(
            ManifestRow(
                trial_id=tid,
                summary=TrialSummary(height_mm=h, seed=k, t_contact_s=t_c, file=rel),
            )
        )
    write_manifest(d / MANIFEST_FILE, rows)
    return d


@pytest.fixture
def damaged_sweep(sweep_dir, tmp_path, request) -> tuple[Path, str]:
    """A copy of the sweep with its second trial damaged (param: a DAMAGE name)."""
    d = tmp_path / "sweep"
    for rel, data in _snapshot(sweep_dir).items():
        (d / rel).parent.mkdir(parents=True, exist_ok=True)
        (d / rel).write_bytes(data)
    victim = sorted((d / sweep_plan.TRIALS_DIR).iterdir())[1]
    victim.write_bytes(DAMAGE[request.param](victim.read_bytes()))
    return d, victim.stem


# -- corrupt trial files --------------------------------------------------------------


@pytest.mark.parametrize("damage", sorted(DAMAGE))
def test_detect_on_a_damaged_trial_is_one_line_exit_2(sweep_dir, tmp_path, capsys, damage):
    f = tmp_path / "t.mcap"
    f.write_bytes(DAMAGE[damage]((sweep_dir / "trials" / "h050_t01.mcap").read_bytes()))
    before = f.read_bytes()
    assert main(["detect", str(f), "--profile", "synthetic"]) == 2
    line = _err_line(capsys)
    assert "t.mcap: truncated or corrupt MCAP file" in line
    assert f.read_bytes() == before


def test_the_metadata_flip_really_changes_the_ground_truth(sweep_dir, tmp_path) -> None:
    """The control for the case above: without the data-section CRC this flip would be
    read as a different (wrong) contact time, not as a corrupt file."""
    data = (sweep_dir / "trials" / "h050_t01.mcap").read_bytes()
    bad = _corrupt.flipped_in_metadata(data)
    assert bad != data and b'"t_contact_s": 9.0' in bad


@pytest.mark.parametrize(
    "damaged_sweep", ["zeroed zstd chunk", "bit flip in a chunk", "truncated"], indirect=True
)
def test_score_skips_a_corrupt_trial_and_counts(damaged_sweep, capsys) -> None:
    d, victim = damaged_sweep
    before = _snapshot(d)
    argv = ["score", str(d), "--profile", "synthetic", "--method", "accel-threshold"]
    assert main(argv) == 0
    captured = capsys.readouterr()
    warnings = [line for line in captured.err.splitlines() if "warning" in line]
    assert len(warnings) == 1 and f"skipped {victim}" in warnings[0], captured.err
    assert "truncated or corrupt MCAP file" in warnings[0]
    assert "paddysim: scored 2 of 3 trials" in captured.err
    assert captured.out.startswith("scored 2 of 3 trials")
    assert _snapshot(d) == before


@pytest.mark.parametrize("damaged_sweep", ["bit flip in the metadata"], indirect=True)
def test_strict_and_budget_fail_on_a_skipped_trial(damaged_sweep, tmp_path, capsys) -> None:
    d, victim = damaged_sweep
    argv = ["score", str(d), "--profile", "synthetic", "--method", "accel-threshold"]
    assert main([*argv, "--strict"]) == 1
    out = capsys.readouterr().out
    assert "FAIL: 1 of 3 trials could not be scored (--strict)" in out
    budget = tmp_path / "b.toml"
    budget.write_text('["accel-threshold"]\nmin_detection_rate = 0.0\n')
    assert main([*argv, "--budget", str(budget), "--json"]) == 1
    doc = json.loads(capsys.readouterr().out)
    assert doc["trials"] == 2 and doc["trials_given"] == 3
    assert doc["failures"] == ["1 of 3 trials could not be scored (--budget)"]
    assert len(doc["skipped"]) == 1 and doc["skipped"][0].startswith(victim)


def test_no_scorable_trial_is_one_line_exit_2(sweep_dir, tmp_path, capsys) -> None:
    files = []
    for name in ("a", "b"):
        f = tmp_path / f"{name}.mcap"
        f.write_bytes(_corrupt.truncated((sweep_dir / "trials" / "h050_t01.mcap").read_bytes()))
        files.append(str(f))
    assert main(["score", *files, "--profile", "synthetic"]) == 2
    line = _err_line(capsys)
    assert "none of the 2 trials could be scored: a: a.mcap: truncated or corrupt" in line
    assert "(and 1 more)" in line


def test_a_corrupt_file_given_directly_is_a_counted_skip(sweep_dir, tmp_path, capsys) -> None:
    good = sweep_dir / "trials" / "h050_t01.mcap"
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(_corrupt.zeroed_chunk(good.read_bytes()))
    argv = ["score", str(good), str(bad), "--profile", "synthetic", "--method", "accel-threshold"]
    assert main(argv) == 0
    err = capsys.readouterr().err
    assert "skipped bad: bad.mcap: truncated or corrupt" in err
    assert "scored 1 of 2 trials" in err


# -- outputs that are inputs ------------------------------------------------------------


def test_detect_refuses_to_overwrite_its_input(sweep_dir, tmp_path, capsys) -> None:
    f = tmp_path / "in.mcap"
    f.write_bytes((sweep_dir / "trials" / "h050_t01.mcap").read_bytes())
    link = tmp_path / "link.mcap"
    link.symlink_to(f)
    before = f.read_bytes()
    for out in (f, link, tmp_path / "." / "in.mcap"):
        assert main(["detect", str(f), "--profile", "synthetic", "--write-mcap", str(out)]) == 2
        line = _err_line(capsys)
        assert f"--write-mcap {out} is an input" in line
        assert f.read_bytes() == before
    assert read_trial_metadata(f)["t_contact_s"] == 8.0  # the ground truth is still there
    assert sorted(p.name for p in tmp_path.iterdir()) == ["in.mcap", "link.mcap"]


def test_score_refuses_to_write_over_the_sweep(sweep_dir, capsys) -> None:
    before = _snapshot(sweep_dir)
    for opt, target in (("--csv", sweep_dir / "manifest.csv"), ("--csv", sweep_dir / "x.csv")):
        rc = main(["score", str(sweep_dir), "--profile", "synthetic", opt, str(target)])
        if target.name == "manifest.csv":
            assert rc == 2
            assert "is an input" in _err_line(capsys)
        else:  # a new file beside the sweep is fine (and is the only change)
            assert rc == 0
            capsys.readouterr()
            target.unlink()
    assert _snapshot(sweep_dir) == before


# -- the same input twice ---------------------------------------------------------------


def test_the_same_sweep_twice_is_scored_once(sweep_dir, capsys) -> None:
    f = sweep_dir / "trials" / "h050_t01.mcap"
    argv = ["score", str(sweep_dir), str(sweep_dir), str(f), "--profile", "synthetic"]
    assert main([*argv, "--method", "accel-threshold,accel-threshold", "--json"]) == 0
    captured = capsys.readouterr()
    doc = json.loads(captured.out)
    assert doc["trials"] == 3 and doc["trials_given"] == 3
    assert [m["method"] for m in doc["methods"]] == ["accel-threshold"]
    assert f"{sweep_dir} given twice; scored once" in captured.err
    assert f"trial file {f} given twice; scored once" in captured.err


# -- sweep resume -----------------------------------------------------------------------


@pytest.mark.heavy
def test_resume_reruns_a_half_truncated_trial(tmp_path, capsys) -> None:
    out = tmp_path / "s"
    argv = ["sweep", "--out", str(out), "--heights", "0,50", "--trials", "1", "--duration", "2"]
    argv += ["--workers", "1", "--trial-fn", "test_sweep:fake_trial", "--no-progress"]
    assert main(argv) == 0
    victim, other = out / "trials" / "h050_t01.mcap", out / "trials" / "h000_t01.mcap"
    good, untouched = victim.read_bytes(), other.read_bytes()
    victim.write_bytes(_corrupt.truncated(good))
    capsys.readouterr()
    assert main(argv) == 0
    captured = capsys.readouterr().out
    assert "h050_t01: h050_t01.mcap: truncated or corrupt MCAP file" in captured
    assert "1 run, 1 skipped, 0 failed" in captured
    assert victim.read_bytes() == good and other.read_bytes() == untouched


def full_schedule_trial(config, seed: int, path: Path):
    """A fake trial of the full schedule: its length depends on the trial (as a drawn
    run-up stretches it), 2-4 s from the seed, recorded in its summary."""
    from test_sweep import fake_trial

    return fake_trial(replace(config, duration_s=2.0 + 0.5 * (seed % 5)), seed, path)


@pytest.mark.heavy
def test_resume_checks_a_full_schedule_trial_against_its_own_length(tmp_path, capsys) -> None:
    """Without --duration each trial's length is its own (the run-up stretches it): the
    resume check takes it from the trial's row, and a valid but short file is run again."""
    from test_sweep import fake_trial

    out = tmp_path / "s"
    argv = ["sweep", "--out", str(out), "--heights", "0,50", "--trials", "1", "--workers", "1"]
    argv += ["--trial-fn", "test_bad_inputs:full_schedule_trial", "--no-progress"]
    assert main(argv) == 0
    rows = {r.trial_id: r for r in read_manifest(out / "manifest.csv")}
    victim = out / "trials" / "h050_t01.mcap"
    good = victim.read_bytes()
    plan = next(p for p in sweep_plan.SweepSpec(trials_per_height={50.0: 1}).plans())
    fake_trial(replace(plan, duration_s=1.0), 1, victim)  # a complete file of 1 s only
    capsys.readouterr()
    assert main(argv) == 0
    length = rows["h050_t01"].summary.duration_s
    assert f"holds 0.95 s of a {length:g} s trial; running it again" in capsys.readouterr().out
    assert victim.read_bytes() == good


def test_a_file_shorter_than_the_trial_is_not_finished(tmp_path) -> None:
    from test_sweep import fake_trial

    plan = sweep_plan.SweepSpec(trials_per_height={0.0: 1}, duration_s=4.0).plans()[0]
    path = tmp_path / "t.mcap"
    fake_trial(plan, plan.seed, path)
    assert file_is_complete(path, 4.0) == ""
    assert file_is_complete(path, 6.0) == "holds 3.95 s of a 6 s trial"
    assert file_is_complete(tmp_path / "none.mcap", 4.0) == "file missing"


def test_sweep_mismatch_says_what_differs(tmp_path, capsys) -> None:
    out = tmp_path / "s"
    base = ["sweep", "--out", str(out), "--trials", "1", "--duration", "1", "--no-progress"]
    base += ["--workers", "1", "--trial-fn", "test_sweep:fake_trial"]
    assert main([*base, "--heights", "0,50,60"]) == 0
    before = _snapshot(out)
    capsys.readouterr()
    assert main([*base, "--heights", "0,40,50,60"]) == 2
    line = _err_line(capsys)
    assert "heights 0,40,50,60 mm asked, 0,50,60 mm there" in line
    assert _snapshot(out) == before


def test_sweep_summary_of_a_file(tmp_path, capsys) -> None:
    f = tmp_path / "manifest.csv"
    f.write_text("not a sweep")
    assert main(["sweep", "--summary", str(f)]) == 2
    assert f"--summary {f} is a file" in _err_line(capsys)
    assert f.read_text() == "not a sweep" and sorted(tmp_path.iterdir()) == [f]


# -- profiles and budgets ---------------------------------------------------------------


@pytest.mark.parametrize(
    ("profile", "message"),
    [
        ({"foo": 1}, "unknown key(s) 'foo'"),
        ({"cusum": {"threshold": "nine"}}, "cusum.threshold: expected a number, got 'nine'"),
        ({"cusum": {"threshold": -9.0}}, "CusumParams.threshold must be finite and > 0"),
        ({"accel_threshold": {"guard_s": -1}}, "AccelThresholdParams.guard_s must be finite"),
        ({"use_gyro": "false"}, "profile use_gyro: expected true or false"),
        ({"model": {"x0": [0, 0]}}, "profile model.x0: expected a list of 6 values, got 2"),
        ({"decision": {"haar": {}}}, "unknown wavelet 'haar'"),
        ({"logistic": {"p_on": 2.0}}, "LogisticParams needs 0 < p_off <= p_on < 1"),
        ({"features": {"recent_s": [0.5, None]}}, "profile features.recent_s[1]: expected"),
    ],
)
def test_a_bad_profile_exits_2_naming_the_key(sweep_dir, tmp_path, capsys, profile, message):
    p = tmp_path / "prof.json"
    p.write_text(json.dumps(profile))
    before = p.read_bytes()
    f = sweep_dir / "trials" / "h050_t01.mcap"
    for argv in (["detect", str(f)], ["score", str(f)]):
        assert main([*argv, "--profile", str(p)]) == 2
        line = _err_line(capsys)
        assert "prof.json" in line and message in line, line
    assert p.read_bytes() == before


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("[paper]\n", "paper: no limits, so it would always pass"),
        ('[paper]\nmode = "offline"\nwavelet = "paul"\n', "paper: no limits"),
        ("[paper.heights.50]\n", "paper.heights.50: no limits"),
    ],
)
def test_a_budget_without_limits_is_refused(sweep_dir, tmp_path, capsys, text, message):
    b = tmp_path / "b.toml"
    b.write_text(text)
    assert main(["score", str(sweep_dir), "--budget", str(b)]) == 2
    line = _err_line(capsys)
    assert "b.toml" in line and message in line
    assert b.read_text() == text


# -- numeric bounds ---------------------------------------------------------------------


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["detect", "{f}", "--rate", "1e6"], "--rate must be a positive number of Hz in [0.2,"),
        (["detect", "{f}", "--rate", "0.01"], "--rate must be a positive number of Hz"),
        (["detect", "--serial", "/dev/null", "--baud", "0"], "argument --baud: must be between"),
        (["score", "{f}", "--workers", "0"], "argument --workers: must be between 1 and 256"),
        (["score", "{f}", "--workers", "100000"], "argument --workers: must be between 1 and 256"),
        (["sweep", "--out", "{d}/s", "--heights", "30", "--workers", "9999"], "between 1 and 256"),
        (["sweep", "--out", "{d}/s", "--heights", "30", "--duration", "1e5"], "(0, 600] s"),
        (["sweep", "--out", "{d}/s", "--heights", "30", "--trials", "1e9"], "invalid int value"),
        (["sweep", "--out", "{d}/s", "--heights", "30", "--trials", "100001"], "1 and 10000"),
        (["simulate", "--height", "30", "--out", "{d}/x.mcap", "--duration", "1e5"], "--duration"),
        (["replicate", "--out", "{d}/r", "--workers", "0"], "argument --workers"),
        (["replicate", "--out", "{d}/r", "--trials", "0"], "argument --trials"),
    ],
)
def test_numeric_options_are_bounded(sweep_dir, tmp_path, capsys, argv, message) -> None:
    f = str(sweep_dir / "trials" / "h050_t01.mcap")
    argv = [a.format(f=f, d=tmp_path) for a in argv]
    assert main(argv) == 2
    assert message in _err_line(capsys)
    assert list(tmp_path.iterdir()) == []  # no output, no empty directory


@pytest.mark.parametrize(
    ("command", "texts"),
    [
        ("detect", ["0.2-1000 Hz", "2400-921600"]),
        ("score", ["1-256"]),
        ("sweep", ["1-256", "1-10000", "(0, 600]"]),
        ("simulate", ["(0, 600]"]),
        ("replicate", ["1-256", "1-10000"]),
    ],
)
def test_bounds_are_stated_in_help(command, texts, capsys) -> None:
    assert main([command, "--help"]) == 0
    text = " ".join(capsys.readouterr().out.split())
    for t in texts:
        assert t in text, (command, t)


# -- output directories and read-only places ------------------------------------------


def test_replicate_on_an_unwritable_place_is_one_line(tmp_path, capsys, monkeypatch) -> None:
    assert main(["replicate", "--out", "/proc/paddysim-test-replicate", "--trials", "1"]) == 2
    assert "cannot create output directory" in _err_line(capsys)

    import paddysim.commands._output as output

    def read_only(*_a, **_k):
        raise OSError(errno.EROFS, "Read-only file system")

    existing = tmp_path / "r"
    existing.mkdir()
    (existing / "keep.txt").write_text("earlier output")
    monkeypatch.setattr(output.tempfile, "TemporaryFile", read_only)
    assert main(["replicate", "--out", str(existing), "--trials", "1"]) == 2
    line = _err_line(capsys)
    assert f"--out {existing}: cannot write to output directory" in line
    assert "Read-only file system" in line
    assert _snapshot(existing) == {"keep.txt": b"earlier output"}


def test_a_refused_sweep_leaves_no_directory(tmp_path, capsys) -> None:
    out = tmp_path / "new" / "s"
    argv = ["sweep", "--out", str(out), "--heights", "30", "--trials", "1", "--no-progress"]
    assert main([*argv, "--scheduler", "tcp://127.0.0.1:1", "--workers", "0"]) == 2
    capsys.readouterr()
    assert list(tmp_path.iterdir()) == []


def test_new_directory_removes_only_what_it_made(tmp_path) -> None:
    (tmp_path / "old").mkdir()
    with pytest.raises(RuntimeError), new_directory(tmp_path / "old" / "a" / "b"):
        raise RuntimeError("refused")
    assert [p.name for p in tmp_path.rglob("*")] == ["old"]
    with pytest.raises(RuntimeError), new_directory(tmp_path / "old" / "c") as d:
        (d / "result.txt").write_text("kept")
        raise RuntimeError("interrupted after writing")
    assert (tmp_path / "old" / "c" / "result.txt").read_text() == "kept"


# -- simulate --video without imageio ---------------------------------------------------


def test_video_without_imageio_fails_before_simulating(tmp_path, capsys, monkeypatch) -> None:
    import paddysim.trial.run

    out = tmp_path / "t.mcap"
    out.write_bytes(b"an earlier trial")

    def no_run(*_a, **_k):
        raise AssertionError("simulated although the video cannot be written")

    monkeypatch.setattr(paddysim.trial.run, "simulate_to_file", no_run)
    monkeypatch.setitem(sys.modules, "imageio", None)
    monkeypatch.setitem(sys.modules, "imageio.v2", None)
    argv = ["simulate", "--height", "30", "--out", str(out), "--video", str(tmp_path / "v.mp4")]
    assert main(argv) == 2
    line = _err_line(capsys)
    assert "--video" in line and "pip install 'paddysim[video]'" in line
    assert out.read_bytes() == b"an earlier trial"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["t.mcap"]


# -- binary junk as CSV -----------------------------------------------------------------


def test_binary_junk_as_csv_does_not_echo_control_bytes(tmp_path, capsys) -> None:
    junk = tmp_path / "junk.csv"
    junk.write_bytes(b"\x1b[2J\x1b]0;owned\x07" + bytes(range(10)) + bytes(range(128, 256)))
    for fmt in ("auto", "csv"):
        assert main(["detect", str(junk), "--format", fmt]) == 2
        line = _err_line(capsys)
        assert line.isprintable() and "junk.csv" in line, repr(line)
        assert "\\x1b" in line and len(line) < 400
    assert junk.read_bytes()[:4] == b"\x1b[2J"


# -- the documentation ------------------------------------------------------------------


def test_readme_examples_use_distinct_sweep_directories() -> None:
    readme = (ROOT / "README.md").read_text()
    outs = re.findall(r"paddysim sweep --out (\S+)", readme)
    assert len(outs) >= 2 and len(set(outs)) == len(outs), outs


def test_relative_links_in_the_docs_resolve() -> None:
    pages = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
    broken = []
    for page in pages:
        for target in re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", page.read_text()):
            if "://" in target or target.startswith("mailto:"):
                continue
            if not (page.parent / target).exists():
                broken.append(f"{page.name}: {target}")
    assert broken == []


# -- replicate: a finished trial that cannot be read ------------------------------------


@pytest.mark.heavy
@pytest.mark.parametrize("damaged_sweep", ["zeroed zstd chunk"], indirect=True)
def test_replicate_skips_an_unreadable_trial_and_strict_fails(
    damaged_sweep, tmp_path, capsys, monkeypatch
) -> None:
    """The sweep step is replaced by the damaged sweep (as if a file were damaged after
    its resume check); the report covers the rest, and --strict exits 1."""
    import paddysim.replicate.run as replicate
    from paddysim.sweep.manifest import read_manifest

    d, victim = damaged_sweep
    out = tmp_path / "rep"

    def fake_sweep(spec, sweep_out, **_kwargs):
        sweep_out = Path(sweep_out)
        sweep_out.parent.mkdir(parents=True, exist_ok=True)
        d.rename(sweep_out)
        rows = read_manifest(sweep_out / MANIFEST_FILE)
        return SweepResult(
            out_dir=sweep_out, rows=rows, skipped=len(rows), ran=0, failed=0, wall_s=0.0
        )

    monkeypatch.setattr(replicate, "run_sweep", fake_sweep)
    argv = ["replicate", "--out", str(out), "--workers", "1", "--no-progress"]
    assert main([*argv, "--profile", "synthetic", "--strict"]) == 1
    captured = capsys.readouterr()
    assert f"paddysim: warning: skipped {victim}: {victim}.mcap: truncated or corrupt" in (
        captured.err
    )
    assert "scored 2 of 3 trials" in captured.out
    assert "FAIL: 1 of 3 trials could not be scored (--strict)" in captured.out
    doc = json.loads((out / "scores.json").read_text())
    assert len(doc["skipped"]) == 1 and doc["skipped"][0].startswith(victim)
