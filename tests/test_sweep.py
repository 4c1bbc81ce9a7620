"""Tests of the sweep machinery (paddysim.sweep.run, paddysim.sweep.summary, ``paddysim sweep``).

The fast fake trial functions below stand in for the simulator: they write a small
valid MCAP whose ``/imu`` payloads are a deterministic function of the trial's seed.
They are module-level so that worker processes (spawn, Dask) import them by name; so
that a worker starts in a fraction of a second, this module imports nothing heavy at its
top (the report's tables, which load scipy.stats and matplotlib, are imported by the test
that uses them).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.writer import Writer

from detector.fileio import atomic_path
from paddysim.cli import main
from paddysim.errors import UsageError
from paddysim.paper import PAPER_OUTCOMES
from paddysim.sweep import executors
from paddysim.sweep import plan as sweep_plan
from paddysim.sweep import run as sweep
from paddysim.sweep.manifest import ManifestRow, read_manifest
from paddysim.sweep.plan import SweepSpec, TrialPlan
from paddysim.sweep.record import SweepMismatch, resolve_callable
from paddysim.sweep.run import run_sweep
from paddysim.trial.results import TrialSummary

TESTS_DIR = Path(__file__).resolve().parent
#: Messages per simulated second in the fake files (the IMU rate).
FAKE_RATE_HZ = 20
#: Per-trial delay of the slow fake, s (long enough to kill a sweep between trials).
SLOW_DELAY_S = 1.0
#: Stranding threshold of the fake outcome model, mm.
FAKE_STRANDING_MM = 45.0


def fake_trial(config: TrialPlan, seed: int, path: Path) -> TrialSummary:
    """Write ``duration_s * 20`` fake ``/imu`` messages drawn from ``seed``; fake outcome."""
    rng = np.random.default_rng(seed)
    n = int(config.duration_s * FAKE_RATE_HZ)
    accel = rng.normal(0.0, 0.1, (n, 3)) + np.array([0.0, 0.0, 9.80665])
    with atomic_path(path) as tmp, open(tmp, "wb") as f:
        writer = Writer(f)
        writer.start(profile="", library="paddysim-tests")
        schema = writer.register_schema(name="FakeImu", encoding="jsonschema", data=b"{}")
        channel = writer.register_channel(topic="/imu", message_encoding="json", schema_id=schema)
        for i in range(n):
            ns = i * 1_000_000_000 // FAKE_RATE_HZ
            data = json.dumps({"accel": accel[i].tolist()}).encode()
            writer.add_message(channel_id=channel, log_time=ns, data=data, publish_time=ns)
        writer.finish()
    stranded = config.height_mm > FAKE_STRANDING_MM and bool(rng.random() < 0.6)
    contact = 3.0 + float(rng.random()) if config.height_mm > 0 else None
    return TrialSummary(
        height_mm=config.height_mm,
        seed=seed,
        t_contact_s=contact,
        stranded=stranded,
        cleared=not stranded,
        duration_s=config.duration_s,
        mean_speed_before_contact_mps=0.09 + 0.01 * float(rng.random()),
        file=str(path),
    )


def slow_fake_trial(config: TrialPlan, seed: int, path: Path) -> TrialSummary:
    """:func:`fake_trial` after a delay (a trial that can be interrupted)."""
    time.sleep(SLOW_DELAY_S)
    return fake_trial(config, seed, path)


def flaky_fake_trial(config: TrialPlan, seed: int, path: Path) -> TrialSummary:
    """Raises when ``crash-<id>`` exists beside the sweep directory, reports failure when
    ``fail-<id>`` does (beside it: a sweep refuses a non-empty directory without a sweep)."""
    out_dir = path.parent.parent.parent
    if (out_dir / f"crash-{config.trial_id}").exists():
        raise RuntimeError(f"worker crash in {config.trial_id}\nwith a second line")
    if (out_dir / f"fail-{config.trial_id}").exists():
        return TrialSummary(
            height_mm=config.height_mm, seed=seed, status="failed", error="diverged at 1.2 s"
        )
    return fake_trial(config, seed, path)


SMALL = SweepSpec(trials_per_height={0.0: 2, 50.0: 2}, seed=3, duration_s=2.0)


def _imu_payloads(path: Path) -> list[bytes]:
    with open(path, "rb") as f:
        return [m.data for _, _, m in make_reader(f).iter_messages(topics=["/imu"])]


def _without_wall(rows: list[ManifestRow]) -> list[tuple[str, dict]]:
    out = []
    for r in rows:
        d = r.summary.to_dict()
        d.pop("wall_s")
        out.append((r.trial_id, d))
    return out


def _part_files(directory: Path) -> list[Path]:
    return [p for p in directory.rglob("*") if p.name.endswith(".part")]


# -- plan: ids, presets, seeds ------------------------------------------------------------


def test_trial_ids_and_paper_preset() -> None:
    assert sweep_plan.trial_id(50.0, 3) == "h050_t03"
    assert sweep_plan.trial_id(0.0, 1) == "h000_t01"
    assert sweep_plan.trial_id(52.5, 1) == "h052p5_t01"
    spec = sweep_plan.spec_from_options(
        preset=None, heights_mm=None, trials=None, seed=0, orientation="across", duration_s=None
    )
    assert spec.preset == "paper"
    plans = spec.plans()
    assert len(plans) == 28
    counts = {h: sum(p.height_mm == h for p in plans) for h in (0.0, 30.0, 40.0, 50.0, 55.0, 60.0)}
    assert counts == {0.0: 3, 30.0: 5, 40.0: 5, 50.0: 5, 55.0: 5, 60.0: 5}
    assert len({p.trial_id for p in plans}) == 28
    assert len({p.seed for p in plans}) == 28
    assert plans[-1].trial_id == "h060_t05" and plans[-1].height_m == pytest.approx(0.06)
    assert all(p.file == f"trials/{p.trial_id}.mcap" for p in plans)


def test_seeds_depend_on_identity_not_order() -> None:
    a = {p.trial_id: p.seed for p in SweepSpec(trials_per_height={0.0: 2, 50.0: 3}).plans()}
    b = {p.trial_id: p.seed for p in SweepSpec(trials_per_height={50.0: 3, 0.0: 2}).plans()}
    c = {p.trial_id: p.seed for p in SweepSpec(trials_per_height={0.0: 2, 50.0: 3}, seed=1).plans()}
    assert a == b
    assert all(a[k] != c[k] for k in a)
    # Stable across processes (no hash randomisation).
    code = "from paddysim.sweep.plan import trial_seed; print(trial_seed(0, 50.0, 3))"
    env = {**os.environ, "PYTHONHASHSEED": "12345"}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    assert int(out.stdout) == a["h050_t03"]


# -- running, determinism, failures ---------------------------------------------------------


@pytest.mark.heavy
def test_small_sweep_in_parallel_writes_complete_manifest(tmp_path: Path) -> None:
    result = run_sweep(SMALL, tmp_path / "s", workers=2, trial_fn=fake_trial, progress=False)
    assert (result.ran, result.skipped, result.failed) == (4, 0, 0)
    rows = read_manifest(tmp_path / "s" / "manifest.csv")
    assert [r.trial_id for r in rows] == ["h000_t01", "h000_t02", "h050_t01", "h050_t02"]
    assert rows == result.rows
    for row, plan in zip(rows, SMALL.plans(), strict=True):
        assert row.summary.status == "ok"
        assert row.summary.seed == plan.seed
        assert row.summary.file == plan.file
        assert row.summary.wall_s > 0.0
        assert len(_imu_payloads(tmp_path / "s" / plan.file)) == 2.0 * FAKE_RATE_HZ
    record = json.loads((tmp_path / "s" / "sweep.json").read_text())
    assert [t["id"] for t in record["trials"]] == [r.trial_id for r in rows]
    assert not _part_files(tmp_path / "s")


@pytest.mark.heavy
def test_failures_are_recorded_and_retried(tmp_path: Path) -> None:
    out = tmp_path / "s"
    (tmp_path / "crash-h000_t02").touch()
    (tmp_path / "fail-h050_t01").touch()
    first = run_sweep(SMALL, out, workers=2, trial_fn=flaky_fake_trial, progress=False)
    status = {r.trial_id: r.summary for r in first.rows}
    assert first.failed == 2 and len(first.rows) == 4
    assert status["h000_t02"].status == "failed"
    assert status["h000_t02"].error == "RuntimeError: worker crash in h000_t02 with a second line"
    assert status["h050_t01"].error == "diverged at 1.2 s"
    assert status["h000_t01"].status == status["h050_t02"].status == "ok"
    done = out / "trials" / "h000_t01.mcap"
    stat = done.stat()
    (tmp_path / "crash-h000_t02").unlink()
    (tmp_path / "fail-h050_t01").unlink()
    second = run_sweep(SMALL, out, workers=2, trial_fn=flaky_fake_trial, progress=False)
    assert (second.ran, second.skipped, second.failed) == (2, 2, 0)
    assert done.stat().st_mtime_ns == stat.st_mtime_ns and done.stat().st_ino == stat.st_ino
    assert [r.summary.status for r in read_manifest(out / "manifest.csv")] == ["ok"] * 4


@pytest.mark.heavy
def test_resume_redoes_missing_files_and_removes_stale_parts(tmp_path: Path) -> None:
    out = tmp_path / "s"
    run_sweep(SMALL, out, workers=2, trial_fn=fake_trial, progress=False)
    (out / "trials" / "h050_t02.mcap").unlink()
    stale = out / "trials" / ".h050_t01.mcap.abcd.part"
    stale.write_bytes(b"half a file")
    again = run_sweep(SMALL, out, workers=2, trial_fn=fake_trial, progress=False)
    assert (again.ran, again.skipped) == (1, 3)
    assert not stale.exists()
    assert (out / "trials" / "h050_t02.mcap").is_file()


def test_resume_refuses_a_different_sweep(tmp_path: Path) -> None:
    out = tmp_path / "s"
    run_sweep(SMALL, out, workers=1, trial_fn=fake_trial, progress=False)
    other = SweepSpec(trials_per_height={0.0: 2, 50.0: 2}, seed=4, duration_s=2.0)
    with pytest.raises(SweepMismatch, match=r"different parameters.*seed"):
        run_sweep(other, out, workers=1, trial_fn=fake_trial, progress=False)
    with pytest.raises(SweepMismatch, match="trial_fn"):
        run_sweep(SMALL, out, workers=1, trial_fn=slow_fake_trial, progress=False)


def test_a_sweep_recorded_under_the_former_module_names_resumes(tmp_path: Path) -> None:
    """sweep.json of a sweep made before the modules moved into layer packages names the
    default functions ``paddysim.sweep:...``: it is the same sweep and resumes."""
    out = tmp_path / "s"
    run_sweep(SMALL, out, workers=1, trial_fn=fake_trial, progress=False)
    record_file = out / "sweep.json"
    record = json.loads(record_file.read_text())
    assert record["config_fn"] == "paddysim.sweep.run:plan_as_config"
    record["config_fn"] = "paddysim.sweep:plan_as_config"
    record_file.write_text(json.dumps(record))
    again = run_sweep(SMALL, out, workers=1, trial_fn=fake_trial, progress=False)
    assert (again.ran, again.skipped) == (0, 4)
    assert resolve_callable("paddysim.sweep:simulate_trial") is sweep.simulate_trial
    with pytest.raises(SweepMismatch, match="config_fn"):
        record["config_fn"] = "paddysim.sweep:runner_config"
        record_file.write_text(json.dumps(record))
        run_sweep(SMALL, out, workers=1, trial_fn=fake_trial, progress=False)


@pytest.mark.heavy
def test_killed_sweep_resumes_without_redoing_finished_trials(tmp_path: Path) -> None:
    out = tmp_path / "s"
    cmd = [
        sys.executable,
        "-m",
        "paddysim",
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
        "--workers",
        "2",
        "--trial-fn",
        "test_sweep:slow_fake_trial",
        "--no-progress",
    ]
    path = [str(TESTS_DIR), str(TESTS_DIR.parent / "src"), os.environ.get("PYTHONPATH", "")]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(path)}
    proc = subprocess.Popen(
        cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, start_new_session=True
    )
    manifest = out / "manifest.csv"
    deadline = time.monotonic() + 60.0
    try:
        while time.monotonic() < deadline:
            if manifest.exists() and read_manifest(manifest):
                break
            assert proc.poll() is None, proc.stderr.read().decode() if proc.stderr else ""
            time.sleep(0.02)
        else:
            pytest.fail("no trial finished within 60 s")
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the sweep and its workers (its own group)
        proc.wait()
        if proc.stderr:
            proc.stderr.close()
    finished = read_manifest(manifest)
    assert 1 <= len(finished) < 4
    stats = {r.trial_id: (out / r.summary.file).stat() for r in finished}
    rerun = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=120)
    assert rerun.returncode == 0, rerun.stderr
    rows = read_manifest(manifest)
    assert [r.trial_id for r in rows] == [p.trial_id for p in SMALL.plans()]
    assert all(r.summary.status == "ok" for r in rows)
    by_id = {r.trial_id: r for r in rows}
    for row in finished:
        assert by_id[row.trial_id] == row
        now = (out / row.summary.file).stat()
        before = stats[row.trial_id]
        assert (now.st_ino, now.st_mtime_ns) == (before.st_ino, before.st_mtime_ns)
    assert f"{len(finished)} of 4 trials already finished" in rerun.stdout
    assert not _part_files(out)


def test_unreachable_scheduler_is_a_usage_error_and_writes_nothing(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    pytest.importorskip("distributed")
    monkeypatch.setattr(executors, "SCHEDULER_CONNECT_TIMEOUT_S", 0.5)
    with pytest.raises(
        UsageError, match=r"cannot connect to the Dask scheduler at tcp://127\.0\.0\.1:1"
    ):
        run_sweep(SMALL, tmp_path / "s", scheduler="tcp://127.0.0.1:1", trial_fn=fake_trial)
    assert not (tmp_path / "s").exists()


# -- with the real simulator (short trials that reach the ridge) ---------------------------

#: 7 s trials: motor on at 2 s, contact with a 50 mm ridge at about 5.5 s.
REAL = SweepSpec(trials_per_height={0.0: 1, 50.0: 2}, seed=11, duration_s=7.0)


@pytest.fixture
def simulator() -> None:
    pytest.importorskip("paddysim.trial.run")


@pytest.mark.sim
@pytest.mark.usefixtures("simulator")
def test_real_simulator_identical_with_one_and_two_workers(tmp_path: Path) -> None:
    one = run_sweep(REAL, tmp_path / "one", workers=1, progress=False)
    two = run_sweep(REAL, tmp_path / "two", workers=2, progress=False)
    assert one.failed == 0, [r.summary.error for r in one.rows]
    assert _without_wall(one.rows) == _without_wall(two.rows)
    contact = {r.trial_id: r.summary.t_contact_s for r in one.rows}
    assert contact["h000_t01"] is None and contact["h050_t01"] is not None
    for plan in REAL.plans():
        payloads = _imu_payloads(tmp_path / "one" / plan.file)
        assert len(payloads) == 7.0 * FAKE_RATE_HZ
        assert payloads == _imu_payloads(tmp_path / "two" / plan.file)
    # Different trials differ (seeds reach the simulator).
    a, b = (_imu_payloads(tmp_path / "one" / f"trials/h050_t0{i}.mcap") for i in (1, 2))
    assert a != b


@pytest.mark.sim
@pytest.mark.usefixtures("simulator")
def test_real_simulator_on_dask_equals_local(tmp_path: Path) -> None:
    distributed = pytest.importorskip("distributed")
    local = run_sweep(REAL, tmp_path / "local", workers=2, progress=False)
    with distributed.LocalCluster(
        n_workers=2, processes=True, threads_per_worker=1, dashboard_address=None
    ) as cluster:
        dask = run_sweep(
            REAL, tmp_path / "dask", scheduler=cluster.scheduler_address, progress=False
        )
    assert dask.failed == 0
    assert _without_wall(dask.rows) == _without_wall(local.rows)
    for plan in REAL.plans():
        assert _imu_payloads(tmp_path / "dask" / plan.file) == _imu_payloads(
            tmp_path / "local" / plan.file
        )


# -- report -------------------------------------------------------------------------------


def _row(tid: str, height: float, **kw) -> ManifestRow:
    return ManifestRow(trial_id=tid, summary=TrialSummary(height_mm=height, seed=1, **kw))


def test_outcome_table_counts_and_means() -> None:
    from paddysim.sweep.summary import format_table, outcome_table

    rows = [
        _row("h050_t01", 50.0, stranded=True, t_contact_s=4.0, mean_speed_before_contact_mps=0.1),
        _row("h050_t02", 50.0, cleared=True, t_contact_s=5.0, mean_speed_before_contact_mps=0.08),
        _row("h050_t03", 50.0, status="failed", error="x", stranded=True),
        _row("h000_t01", 0.0, cleared=True, mean_speed_before_contact_mps=0.09),
    ]
    table = outcome_table(rows)
    assert [o.height_mm for o in table] == [0.0, 50.0]
    zero, fifty = table
    assert (fifty.trials, fifty.ok, fifty.failed, fifty.stranded, fifty.cleared) == (3, 2, 1, 1, 1)
    assert fifty.mean_t_contact_s == pytest.approx(4.5)
    assert fifty.mean_speed_mps == pytest.approx(0.09)
    assert fifty.stranded_fraction == 0.5
    assert fifty.paper == PAPER_OUTCOMES[50.0] == (3, 5)
    assert np.isnan(zero.mean_t_contact_s)
    text = format_table(table)
    lines = text.splitlines()
    assert len(lines) == 3
    assert lines[2].split() == ["50", "3", "2", "1", "1/2", "1/2", "4.50", "90.0", "3/5"]
    assert lines[1].split()[6] == "-"


# -- CLI ----------------------------------------------------------------------------------


@pytest.mark.sim
def test_cli_sweep_and_summary(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "s"
    args = ["sweep", "--out", str(out), "--heights", "0,50", "--trials", "2", "--seed", "3"]
    args += ["--duration", "2", "--workers", "2", "--trial-fn", "test_sweep:fake_trial"]
    assert main([*args, "--no-progress"]) == 0
    captured = capsys.readouterr()
    assert "4 run, 0 skipped, 0 failed" in captured.out
    assert (out / "outcomes.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    (out / "outcomes.png").unlink()
    assert main(["sweep", "--summary", str(out)]) == 0
    table = capsys.readouterr().out.splitlines()
    assert table[0].split()[0] == "height_mm"
    assert [line.split()[0] for line in table[1:3]] == ["0", "50"]
    assert (out / "outcomes.png").is_file()


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--heights=-5,30"], "ridge height -5 mm is outside 0..100 mm"),
        (["--heights", "150"], "ridge height 150 mm is outside 0..100 mm"),
        (["--heights", "0,abc"], "expected comma-separated heights in mm"),
        (["--preset", "nope"], "invalid choice: 'nope'"),
        (["--preset", "paper", "--heights", "30"], "either a preset or heights"),
        (["--trials", "0", "--heights", "30"], "trials per height must be >= 1"),
        (["--duration", "-1"], "duration must be > 0 s"),
        (["--workers", "0"], "worker count must be >= 1"),
        (["--trial-fn", "no_such_module:f"], "cannot import no_such_module:f"),
    ],
)
def test_cli_bad_input_exits_2_with_one_line(
    extra: list[str], message: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = ["sweep", "--out", str(tmp_path / "s"), "--trial-fn", "test_sweep:fake_trial", *extra]
    try:
        code = main(argv)
    except SystemExit as exc:  # argparse's own errors
        code = exc.code
    assert code == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1, err
    assert message in err
    assert not (tmp_path / "s" / "manifest.csv").exists()


def test_cli_unwritable_directory_and_missing_summary(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    argv = ["sweep", "--out", str(blocker / "s"), "--heights", "30", "--trials", "1"]
    assert main([*argv, "--trial-fn", "test_sweep:fake_trial"]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "cannot create output directory" in err
    assert main(["sweep", "--summary", str(tmp_path / "nothing")]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "no sweep manifest" in err


def test_cli_refuses_to_resume_a_different_sweep(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = ["sweep", "--out", str(tmp_path / "s"), "--heights", "30", "--trials", "1"]
    argv += ["--duration", "1", "--workers", "1", "--trial-fn", "test_sweep:fake_trial"]
    assert main([*argv, "--no-progress"]) == 0
    before = (tmp_path / "s" / "manifest.csv").read_bytes()
    capsys.readouterr()
    assert main([*argv, "--no-progress", "--seed", "9"]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "different parameters (seed" in err
    assert (tmp_path / "s" / "manifest.csv").read_bytes() == before
