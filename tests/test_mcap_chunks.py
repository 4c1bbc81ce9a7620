"""Reading through the message indexes gives the mcap library's messages in its order."""

from __future__ import annotations

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.writer import CompressionType, IndexType, Writer

from detector.io.mcap_chunks import IndexedReader, indexed_messages


def _key(item) -> tuple:
    _schema, channel, m = item
    return (channel.topic, m.log_time, m.publish_time, m.sequence, bytes(m.data))


def _write(path, messages, *, flush_at=(), index_types=IndexType.ALL, chunk_size=1 << 20):
    """``messages``: (topic, log time ns, payload) in writing order; the chunk in
    progress is finished before the messages whose positions are in ``flush_at``."""
    with open(path, "wb") as f:
        w = Writer(
            f, chunk_size=chunk_size, compression=CompressionType.ZSTD, index_types=index_types
        )
        w.start()
        sid = w.register_schema("s", "jsonschema", b"{}")
        channels: dict[str, int] = {}
        seq: dict[str, int] = {}
        for k, (topic, t, data) in enumerate(messages):
            if k in flush_at:
                w.flush()
            if topic not in channels:
                channels[topic] = w.register_channel(topic, "json", sid)
            seq[topic] = seq.get(topic, 0) + 1
            w.add_message(
                channels[topic], log_time=t, data=data, publish_time=t + 1, sequence=seq[topic]
            )
        w.finish()


def _both(path, topics):
    """The library's messages, those read through the indexes (None: no indexes), and
    those of the IndexedReader (which falls back to the library without them)."""
    with open(path, "rb") as f:
        reader = make_reader(f)
        want = [_key(x) for x in reader.iter_messages(topics=topics, log_time_order=True)]
        source = indexed_messages(reader.get_summary(), f, topics, validate_crc=True)
        got = None if source is None else [_key(x) for x in source]
    with open(path, "rb") as f:
        indexed = IndexedReader(f, validate_crcs=True, decoder_factories=())
        assert [_key(x) for x in indexed.iter_messages(topics, log_time_order=True)] == want
    return want, got


def _interleaved(rng: np.random.Generator, n: int) -> list[tuple[str, int, bytes]]:
    topics = ("/imu", "/gt/a", "/gt/b", "/motor")
    out = []
    for k in range(n):
        for topic in topics:
            if rng.random() < 0.8:
                out.append(
                    (topic, 1000 * k + int(rng.integers(0, 3)), rng.bytes(int(rng.integers(1, 40))))
                )
    return sorted(out, key=lambda m: m[1])


@pytest.mark.parametrize(
    "topics", [["/imu"], ["/imu", "/motor"], ["/gt/a", "/gt/b", "/imu", "/motor"], ["/none"]]
)
def test_interleaved_topics_in_several_chunks(tmp_path, rng, topics) -> None:
    path = tmp_path / "a.mcap"
    _write(path, _interleaved(rng, 400), chunk_size=2000)  # many chunks
    want, got = _both(path, topics)
    assert got == want
    assert (len(want) > 0) == (topics != ["/none"])


def test_overlapping_chunks_and_equal_stamps_keep_the_librarys_order(tmp_path, rng) -> None:
    """Chunks written topic group by topic group overlap in time; equal log times across
    and within chunks are ordered by chunk position, then record position."""
    msgs = _interleaved(rng, 200)
    sensor = [m for m in msgs if m[0] in ("/imu", "/motor")]
    truth = [m for m in msgs if m[0] not in ("/imu", "/motor")]
    ties = [("/imu", 5000, b"x"), ("/gt/a", 5000, b"y"), ("/imu", 5000, b"z")]
    path = tmp_path / "b.mcap"
    _write(path, sensor + ties[:1] + truth + ties[1:], flush_at=(len(sensor) + 1,))
    for topics in (["/imu"], ["/imu", "/gt/a"], ["/gt/a", "/gt/b", "/imu", "/motor"]):
        want, got = _both(path, topics)
        assert got == want and len(got) > 0


def test_a_file_without_message_indexes_is_left_to_the_library(tmp_path, rng) -> None:
    path = tmp_path / "c.mcap"
    _write(path, _interleaved(rng, 20), index_types=IndexType.CHUNK)
    want, got = _both(path, ["/imu"])
    assert got is None and len(want) > 0


def test_reads_with_time_bounds_or_in_reverse_are_the_librarys(tmp_path, rng) -> None:
    path = tmp_path / "d.mcap"
    _write(path, _interleaved(rng, 100), chunk_size=2000)
    for kwargs in ({"reverse": True}, {"starting_at": 30_000, "ending_before": 60_000}):
        with open(path, "rb") as f:
            want = [_key(x) for x in make_reader(f).iter_messages(["/imu"], **kwargs)]
        with open(path, "rb") as f:
            reader = IndexedReader(f, validate_crcs=True, decoder_factories=())
            got = [_key(x) for x in reader.iter_messages(["/imu"], **kwargs)]
        assert got == want and len(got) > 0, kwargs
