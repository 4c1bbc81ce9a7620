"""The detector's bounds (issue 28): a recording longer than the detector can hold in
memory is refused with the limit named, and the distance to the motor edges is linear in
the samples (bit-identical to the former N x E table)."""

from __future__ import annotations

import time

import numpy as np
import pytest

from detector.decision import edge_distance
from detector.pipeline import MAX_TRACE_SAMPLES
from paddysim.cli import main
from test_readers import DT, synthetic_trace, write_csv


def _table_edge_distance(u, dt: float) -> np.ndarray:
    """The former implementation: an N x E table of sample-to-edge distances."""
    u = np.asarray(u, dtype=float)
    idx = np.flatnonzero(np.diff(u) != 0.0) + 1
    n = np.arange(len(u))
    if idx.size == 0:
        return np.full(len(u), np.inf)
    return dt * np.min(np.abs(n[:, None] - idx[None, :]), axis=1).astype(float)


def test_edge_distance_is_bit_identical_to_the_table(rng) -> None:
    traces = [synthetic_trace(rng).motor, np.zeros(50), np.ones(7), np.array([0.0, 1.0])]
    traces += [(rng.random(int(rng.integers(2, 3000))) < p).astype(float) for p in (0.01, 0.5)]
    traces += [rng.choice([0.0, 0.4, 1.0], size=999)]
    for u in traces:
        for dt in (DT, 1 / 150, 0.0123):
            assert np.array_equal(edge_distance(u, dt), _table_edge_distance(u, dt))


def test_edge_distance_of_a_flickering_ten_hour_command_is_fast(rng) -> None:
    u = (rng.random(720_000) < 0.002).astype(float)  # 10 h at 20 Hz, ~2900 edges
    started = time.perf_counter()
    d = edge_distance(u, DT)
    assert d.shape == u.shape and np.isfinite(d).all()
    # the table would be 720 000 x 2 900 (16 GB): bounded work runs in well under a minute
    assert time.perf_counter() - started < 60.0


def test_a_recording_over_the_limit_is_refused_naming_it(rng, tmp_path, capsys) -> None:
    path = tmp_path / "long.csv"
    write_csv(path, synthetic_trace(rng, n=MAX_TRACE_SAMPLES + 1))
    before = path.read_bytes()
    plot = tmp_path / "p.png"
    assert main(["detect", str(path), "--plot", str(plot)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "internal error" not in err[0], err
    assert f"at most {MAX_TRACE_SAMPLES}" in err[0] and f"{MAX_TRACE_SAMPLES + 1} samples" in err[0]
    assert path.read_bytes() == before and sorted(tmp_path.iterdir()) == [path]


@pytest.mark.parametrize("n", [MAX_TRACE_SAMPLES])
def test_the_limit_itself_is_accepted(rng, n) -> None:
    from detector import pipeline

    trace = synthetic_trace(rng, n=n)
    assert pipeline._check_trace(trace) == []
