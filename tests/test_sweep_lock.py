"""A sweep owns its directory (issue 28): it removes only its own temporary files,
refuses a non-empty directory that holds no sweep, locks the directory against a second
run, and stops at once on Ctrl-C (its workers stopped, not waited for), recording what
finished and leaving no temporary file behind."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from detector.fileio import atomic_path
from paddysim.cli import main
from paddysim.sweep.directory import LOCK_FILE, MANIFEST_FILE, SWEEP_FILE, directory_lock
from paddysim.sweep.manifest import read_manifest
from paddysim.sweep.plan import TrialPlan
from paddysim.sweep.run import run_sweep
from paddysim.trial.results import TrialSummary
from test_sweep import SMALL, fake_trial

TESTS_DIR = Path(__file__).resolve().parent
#: How long an in-flight trial of the hanging fake holds its temporary file, s.
HANG_S = 30.0
#: Longest a Ctrl-C'd sweep may take to return, s: a third of ``HANG_S``, so a sweep that
#: waited for its trials in flight (instead of stopping its workers) cannot pass, however
#: loaded the machine; how fast it stops (the issue's "within a second") is a performance
#: figure, not a unit test's bound.
STOP_WITHIN_S = HANG_S / 3


def hanging_trial(config: TrialPlan, seed: int, path: Path) -> TrialSummary:
    """The first trial of each height finishes at once; the others write half a file
    into their temporary file and hang (an in-flight trial when Ctrl-C comes)."""
    if config.trial_id.endswith("_t01"):
        return fake_trial(config, seed, path)
    with atomic_path(path) as tmp:
        tmp.write_bytes(b"half a trial")
        time.sleep(HANG_S)
    return fake_trial(config, seed, path)


def _err_line(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert "Traceback" not in err[0] and "internal error" not in err[0], err
    return err[0]


def _snapshot(directory: Path) -> dict[str, bytes]:
    return {
        str(p.relative_to(directory)): p.read_bytes() for p in directory.rglob("*") if p.is_file()
    }


def _argv(out: Path, *extra: str) -> list[str]:
    return [
        "sweep",
        "--out",
        str(out),
        "--heights",
        "0,50",
        "--trials",
        "2",
        "--duration",
        "2",
        "--seed",
        "3",
        "--trial-fn",
        "test_sweep:fake_trial",
        "--no-progress",
        *extra,
    ]


def test_resume_removes_only_the_sweeps_own_temporary_files(tmp_path) -> None:
    out = tmp_path / "s"
    run_sweep(SMALL, out, workers=1, trial_fn=fake_trial, progress=False)
    theirs = [out / "bigdownload.zip.part", out / "trials" / "notes.txt.part"]
    ours = [out / ".manifest.csv.k2j4x9q_.part", out / "trials" / ".h050_t01.mcap.a1b2c3d4.part"]
    for path in (*theirs, *ours):
        path.write_bytes(b"data")
    again = run_sweep(SMALL, out, workers=1, trial_fn=fake_trial, progress=False)
    assert (again.ran, again.skipped) == (0, 4)
    assert all(p.read_bytes() == b"data" for p in theirs)
    assert not any(p.exists() for p in ours)


def test_a_non_empty_directory_without_a_sweep_is_refused(tmp_path, capsys) -> None:
    out = tmp_path / "downloads"
    out.mkdir()
    (out / "bigdownload.zip.part").write_bytes(b"precious")
    (out / "report.txt").write_text("mine")
    before = _snapshot(out)
    assert main(_argv(out)) == 2
    assert "not empty and holds no sweep" in _err_line(capsys)
    assert _snapshot(out) == before and sorted(p.name for p in out.iterdir()) == sorted(
        ["bigdownload.zip.part", "report.txt"]
    )


def test_an_empty_directory_is_accepted(tmp_path, capsys) -> None:
    out = tmp_path / "empty"
    out.mkdir()
    assert main(_argv(out, "--workers", "1")) == 0
    assert len(read_manifest(out / MANIFEST_FILE)) == 4


def test_a_second_sweep_on_a_locked_directory_exits_2_naming_the_holder(tmp_path, capsys):
    out = tmp_path / "s"
    assert main(_argv(out, "--workers", "1")) == 0
    capsys.readouterr()
    (out / "trials" / ".h050_t02.mcap.inflight.part").write_bytes(b"the first run's")
    before = _snapshot(out)
    with directory_lock(out):
        assert main(_argv(out, "--workers", "1")) == 2
        line = _err_line(capsys)
    assert f"in use by another sweep (pid {os.getpid()} on " in line
    after = _snapshot(out)
    after.pop(LOCK_FILE)
    before.pop(LOCK_FILE)
    assert after == before  # the holder's temporary file is still there
    assert main(_argv(out, "--workers", "1")) == 0  # released: the same sweep resumes


@pytest.mark.heavy
def test_two_sweeps_at_once_one_is_refused(tmp_path) -> None:
    out = tmp_path / "s"
    env = _env()
    cmd = [sys.executable, "-m", "paddysim", *_argv(out, "--workers", "1")]
    cmd[cmd.index("test_sweep:fake_trial")] = "test_sweep:slow_fake_trial"
    first = subprocess.Popen(cmd, env=env, stderr=subprocess.PIPE, stdout=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 60.0
        while not (out / SWEEP_FILE).exists():
            assert time.monotonic() < deadline and first.poll() is None
            time.sleep(0.02)
        second = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=60)
        assert second.returncode == 2, second.stderr
        lines = second.stderr.strip().splitlines()
        assert len(lines) == 1 and f"pid {first.pid} on" in lines[0], lines
        assert first.wait(timeout=60) == 0, first.stderr.read().decode()
    finally:
        if first.poll() is None:
            first.kill()
        first.wait()
        first.stderr.close()
    rows = read_manifest(out / MANIFEST_FILE)
    assert [r.summary.status for r in rows] == ["ok"] * 4


def _env() -> dict[str, str]:
    path = [str(TESTS_DIR), str(TESTS_DIR.parent / "src"), os.environ.get("PYTHONPATH", "")]
    return {**os.environ, "PYTHONPATH": os.pathsep.join(path)}


@pytest.mark.heavy
def test_ctrl_c_stops_the_workers_records_what_finished_and_cleans_up(tmp_path) -> None:
    out = tmp_path / "s"
    argv = _argv(out, "--workers", "2")
    argv[argv.index("test_sweep:fake_trial")] = "test_sweep_lock:hanging_trial"
    argv[argv.index("2")] = "3"  # --trials 3: six trials, four of them hang
    proc = subprocess.Popen(
        [sys.executable, "-m", "paddysim", *argv],
        env=_env(),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        start_new_session=True,
    )
    manifest = out / MANIFEST_FILE
    try:
        deadline = time.monotonic() + 60.0
        while time.monotonic() < deadline:
            parts = list((out / "trials").glob(".*.part")) if (out / "trials").is_dir() else []
            if len(parts) == 2 and manifest.exists() and read_manifest(manifest):
                break  # one trial done, two hanging with their temporary files
            assert proc.poll() is None, proc.stderr.read().decode()
            time.sleep(0.02)
        else:
            pytest.fail("the sweep did not reach two hanging trials within 60 s")
        sent = time.monotonic()
        os.killpg(proc.pid, signal.SIGINT)  # as a terminal's Ctrl-C: the whole group
        rc = proc.wait(timeout=HANG_S)
        took = time.monotonic() - sent
        err = proc.stderr.read().decode()
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
        proc.stderr.close()
    assert rc == 130 and err.strip() == "paddysim: interrupted", err
    assert took < STOP_WITHIN_S, f"took {took:.2f} s: it waited for the trials in flight?"
    assert not [p for p in out.rglob("*") if p.name.endswith(".part")]
    rows = read_manifest(manifest)
    done = {f.name for f in (out / "trials").iterdir()}
    assert rows and all(r.summary.status == "ok" for r in rows)
    # only trials that finish at once are recorded: the hanging ones were stopped, not run
    assert all(r.trial_id.endswith("_t01") for r in rows), [r.trial_id for r in rows]
    assert {Path(r.summary.file).name for r in rows} == done  # every file finished is recorded


def test_a_full_disk_at_the_manifest_rewrite_is_one_line_naming_it(
    tmp_path, capsys, monkeypatch
) -> None:
    import csv
    import errno

    out = tmp_path / "s"

    def full(self, row):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(csv.DictWriter, "writerow", full)  # the first finished trial's row
    assert main(_argv(out, "--workers", "1")) == 2
    line = _err_line(capsys)
    assert str(out / MANIFEST_FILE) in line and "No space left on device" in line
    assert not [p for p in out.rglob("*") if p.name.endswith(".part")]
    monkeypatch.undo()
    assert main(_argv(out, "--workers", "1")) == 0  # the disk has room again: it resumes
    assert len(read_manifest(out / MANIFEST_FILE)) == 4
