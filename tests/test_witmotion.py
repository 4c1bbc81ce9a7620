"""The HWT905 binary frame parser: checksums, corrupt/truncated frames, resync, fuzzing."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from detector.io.checks import STANDARD_GRAVITY
from detector.io.witmotion.parser import WitFrameParser
from detector.io.witmotion.protocol import (
    DEFAULT_SCALES,
    FRAME_LEN,
    TYPE_MAG,
    TYPE_TIME,
    checksum,
    encode_frame,
    encode_sample,
    quantise,
)

S = DEFAULT_SCALES


def _samples(rng: np.random.Generator, n: int, *, angles: bool = True):
    out = []
    for _ in range(n):
        a = quantise(rng.normal(0, 5, 3), S.accel_lsb)
        w = quantise(rng.normal(0, 1, 3), S.gyro_lsb)
        e = quantise(rng.uniform(-3, 3, 3), S.angle_lsb) if angles else None
        out.append((a, w, e))
    return out


def _stream(samples) -> bytes:
    return b"".join(encode_sample(a, w, e) for a, w, e in samples)


def _parse(data: bytes, chunks: list[int] | None = None):
    parser = WitFrameParser()
    out = []
    if chunks is None:
        out += parser.feed(data)
    else:
        pos = 0
        for size in chunks:
            out += parser.feed(data[pos : pos + size])
            pos += size
        out += parser.feed(data[pos:])
    out += parser.flush()
    return out, parser.stats


def _assert_same(got, expected) -> None:
    assert len(got) == len(expected)
    for s, (a, w, e) in zip(got, expected, strict=True):
        np.testing.assert_allclose(s.accel, a, rtol=0, atol=1e-12)
        np.testing.assert_allclose(s.gyro, w, rtol=0, atol=1e-12)
        if e is None:
            assert s.angles is None
        else:
            np.testing.assert_allclose(s.angles, e, rtol=0, atol=1e-12)


def test_frame_layout_and_checksum():
    frame = encode_frame(0x51, (1, -1, 32767, -32768))
    assert len(frame) == FRAME_LEN
    assert frame[:2] == b"\x55\x51"
    assert frame[2:10] == bytes([0x01, 0x00, 0xFF, 0xFF, 0xFF, 0x7F, 0x00, 0x80])
    assert frame[10] == sum(frame[:10]) & 0xFF == checksum(frame)


def test_scales_are_the_datasheet_full_scales():
    # 16 g, 2000 deg/s and 180 deg per 32768 counts
    data = encode_frame(0x51, (16384, 0, -32768, 2500))
    data += encode_frame(0x52, (16384, 0, 0, 0)) + encode_frame(0x53, (16384, 0, 0, 0))
    got, _ = _parse(data)
    assert got[0].accel[0] == pytest.approx(8 * STANDARD_GRAVITY)
    assert got[0].accel[2] == pytest.approx(-16 * STANDARD_GRAVITY)
    assert got[0].gyro[0] == pytest.approx(math.radians(1000))
    assert got[0].angles[0] == pytest.approx(math.radians(90))
    assert got[0].temperature_c == pytest.approx(25.0)


def test_valid_stream_parses_exactly(rng):
    samples = _samples(rng, 50)
    got, stats = _parse(_stream(samples))
    _assert_same(got, samples)
    assert stats.frames == 150 and stats.samples == 50 and stats.problems == 0
    assert stats.garbage_bytes == 0


def test_encoder_saturates_like_the_registers():
    got, _ = _parse(encode_sample(np.array([1e3, -1e3, 0.0]), np.array([100.0, 0.0, 0.0])))
    assert got[0].accel[0] == pytest.approx(32767 * S.accel_lsb)
    assert got[0].accel[1] == pytest.approx(-32768 * S.accel_lsb)
    assert got[0].gyro[0] == pytest.approx(32767 * S.gyro_lsb)


def test_corrupt_frame_is_skipped_and_counted(rng):
    samples = _samples(rng, 10)
    data = bytearray(_stream(samples))
    data[3 * 3 * FRAME_LEN + 4] ^= 0x10  # a data byte of sample 3's accel frame
    got, stats = _parse(bytes(data))
    _assert_same(got, samples[:3] + samples[4:])
    assert stats.bad_checksum == 1
    assert stats.dropped_frames == 2  # its gyro and angle frames have no accel frame
    assert stats.truncated == 0


def test_truncated_frame_is_skipped_and_counted(rng):
    samples = _samples(rng, 10)
    data = _stream(samples)
    cut = 5 * 3 * FRAME_LEN + FRAME_LEN  # sample 5's gyro frame ...
    data = data[: cut + 6] + data[cut + FRAME_LEN :]  # ... loses its last 5 bytes
    got, stats = _parse(data)
    _assert_same(got, samples[:5] + samples[6:])
    assert stats.truncated == 1
    assert stats.bad_checksum == 0
    assert stats.dropped_frames == 2  # sample 5's accel (no gyro) and angle frames


def test_truncated_tail_is_counted_at_flush(rng):
    samples = _samples(rng, 3)
    got, stats = _parse(_stream(samples)[:-4])
    _assert_same(got, [*samples[:2], (samples[2][0], samples[2][1], None)])
    assert stats.truncated == 1


def test_resynchronises_after_garbage(rng):
    samples = _samples(rng, 6)
    frames = [_stream([s]) for s in samples]
    fake_header = bytes([0x55, 0x51, 0x00, 0x13, 0x55, 0x99, 0x07])
    garbage = fake_header + bytes(rng.integers(0, 0x50, 40, dtype=np.uint8))  # no 0x55
    data = frames[0] + garbage + b"".join(frames[1:3]) + b"\x00\x55" + b"".join(frames[3:])
    got, stats = _parse(data)
    _assert_same(got, samples)
    # the fake header "55 51" takes 11 bytes as one corrupt frame ("55 99": unknown type,
    # no valid frame inside it); the other 36 bytes and the "00" are garbage; the stray
    # "55" before "55 51 ..." reads as a header of type 0x55 cut short by a valid frame
    assert stats.bad_checksum == 1
    assert stats.garbage_bytes == 36 + 1
    assert stats.truncated == 1
    assert stats.dropped_frames == 0


def test_stream_without_angle_frames(rng):
    samples = _samples(rng, 5, angles=False)
    parser = WitFrameParser()
    first = parser.feed(_stream(samples))
    assert len(first) == 4  # the last sample is complete only when the stream ends
    got = first + parser.flush()
    _assert_same(got, samples)


def test_other_frame_types_are_counted_and_skipped(rng):
    samples = _samples(rng, 4)
    extra = encode_frame(TYPE_TIME, (0x0518, 0x0C0A, 0x011E, 250))
    extra += encode_frame(TYPE_MAG, (1, 2, 3, 2500))
    data = b"".join(extra + _stream([s]) for s in samples)
    got, stats = _parse(data)
    _assert_same(got, samples)
    assert stats.other_frames == 8 and stats.problems == 0


# --- property-based fuzzing -------------------------------------------------------------------

_FUZZ = settings(max_examples=150, deadline=None)


@_FUZZ
@given(data=st.binary(max_size=600), cuts=st.lists(st.integers(0, 64), max_size=30))
def test_random_bytes_and_chunkings_never_crash(data, cuts):
    got, stats = _parse(data, cuts)
    for s in got:
        assert s.accel.shape == (3,) and np.all(np.isfinite(s.accel))
    assert stats.samples == len(got)
    assert stats.frames >= 2 * stats.samples


@_FUZZ
@given(data=st.binary(max_size=400), cuts=st.lists(st.integers(0, 40), max_size=30))
def test_any_stream_parses_the_same_whatever_the_chunking(data, cuts):
    # a valid stream with random bytes spliced in, fed in random chunks
    base = encode_sample(np.array([1.0, -2.0, 9.8]), np.array([0.1, 0.0, -0.1]), None)
    stream = base + data + base
    whole, whole_stats = _parse(stream)
    chunked, chunked_stats = _parse(stream, cuts)
    assert whole_stats == chunked_stats
    assert len(whole) == len(chunked)
    for a, b in zip(whole, chunked, strict=True):
        np.testing.assert_array_equal(a.accel, b.accel)
        np.testing.assert_array_equal(a.gyro, b.gyro)


@_FUZZ
@given(
    seed=st.integers(0, 2**32 - 1),
    n=st.integers(1, 12),
    cuts=st.lists(st.integers(0, 50), max_size=40),
)
def test_valid_stream_split_at_random_points_gives_the_same_samples(seed, n, cuts):
    samples = _samples(np.random.default_rng(seed), n)
    got, stats = _parse(_stream(samples), cuts)
    _assert_same(got, samples)
    assert stats.problems == 0 and stats.garbage_bytes == 0
