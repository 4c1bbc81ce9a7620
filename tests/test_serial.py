"""Live serial input: the sample stream, and ``paddysim detect --serial`` over a pty."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
import tty

import numpy as np
import pytest

from detector.estimation.synthetic import collision_trace
from detector.io.checks import parse_mount
from detector.io.serial_stream import SampleStream
from detector.io.witmotion.protocol import encode_sample

RATE_HZ = 20.0  # the paper's IMU rate
REPLAY_S = 13.0  # s of capture replayed: the seed-1 collision is decided at ~8 s and ~12 s


def _capture(seed: int = 1, duration_s: float = REPLAY_S) -> list[bytes]:
    trace = collision_trace(np.random.default_rng(seed), t_c=8.0).trace
    n = round(duration_s * RATE_HZ)
    return [encode_sample(trace.accel[k], trace.gyro[k], trace.angles[k]) for k in range(n)]


# --- SampleStream without a port ---------------------------------------------------------------


def test_stream_stamps_at_the_rate_and_applies_the_mount(rng):
    frames = b"".join(
        encode_sample(np.array([1.0, 2.0, 9.8]), np.array([0.1, 0.2, 0.3])) for _ in range(5)
    )
    chunks = [frames[i : i + 7] for i in range(0, len(frames), 7)] + [None]
    it = iter(chunks)
    clock = iter(np.arange(100) * 0.013)
    stream = SampleStream(
        lambda: next(it), rate_hz=20.0, mount=parse_mount("x=-y,y=x,z=z"), clock=lambda: next(clock)
    )
    got = list(stream)
    assert len(got) == 5
    np.testing.assert_allclose([s.t for s in got], np.arange(5) * 0.05)
    assert got[0].accel[0] == pytest.approx(-2.0, abs=5e-3)
    assert got[0].accel[1] == pytest.approx(1.0, abs=5e-3)
    assert got[-1].arrival_s > 0
    assert stream.stats.samples == 5


def test_stream_arrival_stamps_and_end_on_oserror():
    frames = encode_sample(np.zeros(3), np.zeros(3))
    calls = iter([frames, frames, b""])

    def read():
        try:
            return next(calls)
        except StopIteration:
            raise OSError(5, "Input/output error") from None

    clock = iter([10.0, 10.07, 10.5])
    got = list(SampleStream(read, stamp="arrival", clock=lambda: next(clock)))
    # the second sample is emitted when the stream ends (no angle frames: flush)
    assert [s.t for s in got] == pytest.approx([0.0, 0.07])


# --- end to end over a pseudo-terminal ----------------------------------------------------------


def _start(slave_name: str, *extra: str) -> subprocess.Popen:
    # The capture comes from the filter's own model (src/detector/estimation/synthetic.py):
    # its profile.
    argv = [
        sys.executable,
        "-m",
        "paddysim",
        "detect",
        "--serial",
        slave_name,
        "--baud",
        "115200",
        "--profile",
        "synthetic",
    ]
    return subprocess.Popen(
        [*argv, *extra], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, bufsize=1
    )


def _cleanup(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.kill()
        proc.wait(timeout=5)


def _read_lines(stream, t0: float, lines: list) -> threading.Thread:
    """Collect (arrival time - t0, line) from a pipe in a background thread."""

    def pump() -> None:
        with stream:
            for line in stream:
                lines.append((time.monotonic() - t0, line.rstrip("\n")))

    thread = threading.Thread(target=pump, daemon=True)
    thread.start()
    return thread


def _wait_for(proc: subprocess.Popen, lines: list, text: str, timeout_s: float) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if any(text in line for _t, line in lines):
            return
        if proc.poll() is not None:
            raise AssertionError(f"command ended early ({proc.returncode})")
        time.sleep(0.02)
    raise AssertionError(f"no {text!r} in output within {timeout_s} s: {lines}")


@pytest.mark.heavy
def test_detect_serial_end_to_end_over_a_pty():
    master, slave = os.openpty()
    tty.setraw(slave)
    frames = _capture()
    t0 = time.monotonic()
    proc = _start(os.ttyname(slave), "--method", "paper", "--motor-on", "2", "--motor-off", "14")
    lines: list[tuple[float, str]] = []
    errors: list[tuple[float, str]] = []
    pumps = [_read_lines(proc.stdout, t0, lines), _read_lines(proc.stderr, t0, errors)]
    try:
        _wait_for(proc, lines, "listening", timeout_s=30.0)
        start = time.monotonic()
        for k, frame in enumerate(frames):  # replay at 20 Hz
            os.write(master, frame)
            time.sleep(max(0.0, start + (k + 1) / RATE_HZ - time.monotonic()))
        replay_end = time.monotonic() - t0
        time.sleep(0.3)
    finally:
        os.close(master)  # hang-up: the command must end cleanly
        try:
            code = proc.wait(timeout=15)
        finally:
            _cleanup(proc)
            os.close(slave)
    for pump in pumps:
        pump.join(timeout=5)
    assert code == 0, errors
    assert errors == [], errors
    detections = [(t, line) for t, line in lines if "collision at" in line]
    assert detections, lines
    # printed as decided: the first one well before the replay ended
    assert detections[0][0] < replay_end - 1.0, (detections, replay_end)
    assert "decided at" in detections[0][1]
    ends = [line for _t, line in lines if line.startswith("end of stream after")]
    n = int(ends[0].split()[4])
    assert len(frames) - 1 <= n <= len(frames)
    assert lines[-1][1].startswith("verdict: collision detected at")


@pytest.mark.heavy
@pytest.mark.parametrize(("json_mode", "method"), [(False, "paper"), (True, "cusum")])
def test_detect_serial_ctrl_c_ends_cleanly(json_mode, method):
    master, slave = os.openpty()
    tty.setraw(slave)
    proc = _start(os.ttyname(slave), "--method", method, *(["--json"] if json_mode else []))
    t0 = time.monotonic()
    lines: list[tuple[float, str]] = []
    errors: list[tuple[float, str]] = []
    pumps = [_read_lines(proc.stdout, t0, lines), _read_lines(proc.stderr, t0, errors)]
    try:
        _wait_for(proc, errors if json_mode else lines, "listening", timeout_s=30.0)
        os.write(master, b"".join(_capture(duration_s=1.0)))
        time.sleep(1.0)
        proc.send_signal(signal.SIGINT)
        code = proc.wait(timeout=15)
    finally:
        _cleanup(proc)
        os.close(master)
        os.close(slave)
    for pump in pumps:
        pump.join(timeout=5)
    assert code == 0, errors
    assert not any("Traceback" in line for _t, line in errors)
    text = [line for _t, line in lines]
    if json_mode:
        docs = [json.loads(line) for line in text]  # JSON Lines only
        end = docs[-1]
        assert end["event"] == "end" and end["mode"] == "online"
        assert end["method"] == "cusum"
        assert {"file", "method", "wavelet", "t0_stamp_s", "detections", "warnings"} <= set(end)
        assert any("motor assumed on" in w for w in end["warnings"])
    else:
        assert "end of stream after 20 samples" in text  # all 1 s of samples were read
        assert text[-1] == "verdict: no collision detected"


def test_missing_pyserial_is_a_one_line_usage_error(monkeypatch, capsys):
    from paddysim.cli import main

    monkeypatch.setitem(sys.modules, "serial", None)  # import serial -> ImportError
    assert main(["detect", "--serial", "/dev/ttyUSB0"]) == 2
    err = capsys.readouterr().err
    assert (
        err == "paddysim: error: live serial input needs pyserial: pip install 'paddysim[serial]'\n"
    )


# --- the live loop (detector.io.streaming) ------------------------------------------------------


def test_run_stream_gates_the_motor_and_reports_as_decided():
    from types import SimpleNamespace

    from detector.decision import Detection
    from detector.io.checks import motor_from_times
    from detector.io.streaming import run_stream

    class Echo:  # decides a collision at every motor start edge
        def __init__(self):
            self.u: list[float] = []

        def push(self, t, accel, gyro, u_m):
            self.u.append(u_m)
            edge = len(self.u) > 1 and u_m > self.u[-2]
            return [Detection(t_collision_s=t, t_decision_s=t, strength=1.0)] if edge else []

    class Risk:
        def push(self, t, accel, gyro, u_m, dets):
            return [SimpleNamespace(t_collision_s=d.t_collision_s, p_stranded=0.5) for d in dets]

    t = np.arange(40) * 0.05
    samples = [SimpleNamespace(t=float(x), accel=np.zeros(3), gyro=np.zeros(3)) for x in t]
    seen, risks = [], []
    det = Echo()
    record = run_stream(
        samples,
        det,
        motor_on_s=0.5,
        motor_off_s=1.5,
        risk=Risk(),
        on_detection=seen.append,
        on_risk=risks.append,
    )
    assert det.u == list(motor_from_times(t, 0.5, 1.5))  # the readers' rule, sample by sample
    assert [d.t_collision_s for d in seen] == pytest.approx([0.5])
    assert record.detections == seen and record.risks == risks and len(risks) == 1
    trace = record.trace(t0_stamp_s=0.0, source="test")
    assert trace.n == 40 and np.array_equal(trace.motor, det.u)


def test_run_stream_ends_on_ctrl_c():
    from types import SimpleNamespace

    from detector.io.streaming import run_stream

    def samples():
        for k in range(5):
            yield SimpleNamespace(t=k * 0.05, accel=np.zeros(3), gyro=np.zeros(3))
        raise KeyboardInterrupt

    class Quiet:
        def push(self, t, accel, gyro, u_m):
            return []

    record = run_stream(samples(), Quiet())
    assert record.interrupted and record.n == 5 and record.motor == [1.0] * 5
