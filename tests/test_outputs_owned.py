"""Outputs replace only what they own (issue 28): a symbolic link is written through to
its target, a device or FIFO is refused before any work, an existing file keeps its
mode, and every operating-system error is one line, exit 2, naming the file."""

from __future__ import annotations

import csv
import errno
import os
import stat
from pathlib import Path

import numpy as np
import pytest

from _trial_files import write_clear_set
from detector.fileio import NotARegularFile, atomic_path, is_part_of, part_prefix
from paddysim.cli import main
from test_readers import synthetic_trace, write_csv


def _err_line(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert "Traceback" not in err[0] and "internal error" not in err[0], err
    return err[0]


@pytest.fixture(scope="module")
def trials(tmp_path_factory) -> list[str]:
    return write_clear_set(tmp_path_factory.mktemp("owned"))


@pytest.fixture
def csv_in(tmp_path) -> Path:
    path = tmp_path / "in.csv"
    write_csv(path, synthetic_trace(np.random.default_rng(3)))
    return path


SCORE = ["--profile", "synthetic", "--method", "accel-threshold"]


def test_atomic_path_writes_through_a_symlink(tmp_path) -> None:
    target = tmp_path / "real.txt"
    target.write_text("old")
    link = tmp_path / "link.txt"
    link.symlink_to(target)
    with atomic_path(link) as tmp:
        tmp.write_text("new")
    assert link.is_symlink() and target.read_text() == "new"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["link.txt", "real.txt"]


def test_atomic_path_keeps_the_mode_of_an_existing_file(tmp_path) -> None:
    target = tmp_path / "private.txt"
    target.write_text("old")
    target.chmod(0o600)
    with atomic_path(target) as tmp:
        tmp.write_text("new")
    assert stat.S_IMODE(target.stat().st_mode) == 0o600 and target.read_text() == "new"


def test_atomic_path_refuses_a_fifo_before_any_work(tmp_path) -> None:
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    with pytest.raises(NotARegularFile, match="FIFO"), atomic_path(fifo):
        pytest.fail("the body ran")
    assert stat.S_ISFIFO(fifo.lstat().st_mode) and list(tmp_path.iterdir()) == [fifo]


def test_atomic_path_names_the_output_on_a_full_disk(tmp_path) -> None:
    out = tmp_path / "out.bin"
    with pytest.raises(OSError) as info, atomic_path(out) as tmp, open(tmp, "wb") as f:
        f.write(b"x")
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
    assert info.value.filename == str(out) and info.value.errno == errno.ENOSPC
    assert list(tmp_path.iterdir()) == []


def test_part_names_fit_the_name_limit_and_are_recognised() -> None:
    long = "x" * 250 + ".mcap"
    prefix = part_prefix(long)
    assert len(os.fsencode(prefix)) + 8 + len(".part") <= 255
    assert is_part_of(prefix + "abcdefgh.part", long)
    assert not is_part_of("bigdownload.zip.part", long)
    assert not is_part_of(".trial.mcap.abcdefgh.part", "other.mcap")


def test_detect_plot_onto_a_fifo_is_refused(csv_in, tmp_path, capsys) -> None:
    fifo = tmp_path / "out.png"
    os.mkfifo(fifo)
    before = csv_in.read_bytes()
    assert main(["detect", str(csv_in), "--plot", str(fifo)]) == 2
    assert "FIFO" in _err_line(capsys)
    assert stat.S_ISFIFO(fifo.lstat().st_mode) and csv_in.read_bytes() == before


def test_detect_plot_onto_a_device_through_a_link_is_refused(csv_in, tmp_path, capsys) -> None:
    link = tmp_path / "null.png"
    link.symlink_to(os.devnull)
    assert main(["detect", str(csv_in), "--plot", str(link)]) == 2
    assert "device" in _err_line(capsys)
    assert stat.S_ISCHR(os.stat(os.devnull).st_mode) and link.is_symlink()


def test_simulate_out_onto_a_fifo_is_refused(tmp_path, capsys) -> None:
    fifo = tmp_path / "t.mcap"
    os.mkfifo(fifo)
    assert main(["simulate", "--height", "50", "--out", str(fifo)]) == 2
    assert "FIFO" in _err_line(capsys)
    assert stat.S_ISFIFO(fifo.lstat().st_mode)


def test_score_csv_through_a_symlink_writes_its_target(trials, tmp_path, capsys) -> None:
    target = tmp_path / "real.csv"
    target.write_text("old\n")
    target.chmod(0o600)
    link = tmp_path / "scores.csv"
    link.symlink_to(target)
    assert main(["score", *trials, *SCORE, "--csv", str(link)]) == 0
    assert link.is_symlink() and stat.S_IMODE(target.stat().st_mode) == 0o600
    with target.open() as f:
        assert len(list(csv.DictReader(f))) == 3


def test_a_file_name_over_255_bytes_is_one_line(csv_in, tmp_path, capsys) -> None:
    out = tmp_path / ("x" * 300 + ".mcap")
    assert main(["detect", str(csv_in), "--write-mcap", str(out)]) == 2
    assert "too long" in _err_line(capsys)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["in.csv"]


def test_a_full_disk_in_score_csv_is_exit_2_naming_the_file(
    trials, tmp_path, capsys, monkeypatch
) -> None:
    out = tmp_path / "scores.csv"
    out.write_text("earlier\n")

    def full(self) -> None:
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(csv.DictWriter, "writeheader", full)
    assert main(["score", *trials, *SCORE, "--csv", str(out)]) == 2
    line = _err_line(capsys)
    assert str(out) in line and "No space left on device" in line
    assert out.read_text() == "earlier\n" and sorted(tmp_path.iterdir()) == [out]


def test_a_full_disk_in_detect_write_mcap_is_exit_2_naming_the_file(
    csv_in, tmp_path, capsys, monkeypatch
) -> None:
    import detector.io.mcap_writer as writer

    out = tmp_path / "out.mcap"

    def full(*args, **kwargs):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(writer.McapWriter, "start", full)
    assert main(["detect", str(csv_in), "--write-mcap", str(out)]) == 2
    line = _err_line(capsys)
    assert str(out) in line and "No space left on device" in line
    assert sorted(p.name for p in tmp_path.iterdir()) == ["in.csv"]


def test_help_opens_with_what_paddysim_does(capsys) -> None:
    assert main(["--help"]) == 0
    out = capsys.readouterr().out
    assert "``" not in out and "collisions" in out.split("positional")[0]
