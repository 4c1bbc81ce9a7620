"""Readers (MCAP, CSV, WitMotion text and binary), their shared checks, and bad inputs.

The helpers at the top (a synthetic trace exactly representable in the HWT905 registers
and a writer per format) are imported by test_cli_detect.py and test_serial.py.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from detector.io import ReadError, ReadOptions, detect_format, parse_mount, read_trace
from detector.io.checks import STANDARD_GRAVITY, CheckLimits
from detector.io.csv_reader import read_csv
from detector.io.mcap_reader import read_mcap
from detector.io.mcap_writer import write_detection_mcap
from detector.io.witmotion.binary import read_witmotion_bin
from detector.io.witmotion.protocol import DEFAULT_SCALES, encode_sample, quantise
from detector.io.witmotion.text import read_witmotion_txt
from detector.trace import ImuTrace

DT = 0.05  # s, 20 Hz as in the paper
DURATION = 20.0  # s
MOTOR_ON, MOTOR_OFF = 2.0, 14.0  # s
PITCH_HZ = 1.33  # star-wheel pitching, Hz (8 lobes x 10 rpm)
T_BUMP = 7.0  # s, a collision-like deceleration in the synthetic trace


def synthetic_trace(rng: np.random.Generator, *, n: int | None = None) -> ImuTrace:
    """A driving trace whose values are whole register counts (exact in every format)."""
    n = n or round(DURATION / DT)
    t = np.arange(n) * DT
    motor = ((t >= MOTOR_ON) & (t < MOTOR_OFF)).astype(float)
    phase = 2 * np.pi * PITCH_HZ * t
    bump = np.exp(-0.5 * ((t - T_BUMP) / 0.3) ** 2)
    theta = 0.03 * np.sin(phase) * motor
    ax = 0.3 * motor * np.sin(phase) - 1.5 * bump - STANDARD_GRAVITY * np.sin(theta)
    az = STANDARD_GRAVITY * np.cos(theta) + 0.1 * motor * np.cos(phase)
    accel = np.column_stack([ax, 0.02 * rng.standard_normal(n), az])
    accel += 0.01 * rng.standard_normal((n, 3))
    gyro = np.column_stack(
        [
            0.01 * rng.standard_normal(n),
            0.03 * 2 * np.pi * PITCH_HZ * np.cos(phase) * motor,
            0.01 * rng.standard_normal(n),
        ]
    )
    angles = np.column_stack([0.01 * rng.standard_normal(n), theta, 0.2 + 0.001 * t])
    s = DEFAULT_SCALES
    return ImuTrace(
        t=t,
        accel=quantise(accel, s.accel_lsb),
        gyro=quantise(gyro, s.gyro_lsb),
        angles=quantise(angles, s.angle_lsb),
        motor=motor,
        source="synthetic",
    )


@dataclass(frozen=True)
class _NoDetections:
    """A result with nothing but the run description (to write an input-only MCAP)."""

    method: str = "none"
    wavelet: str = "none"
    mode: str = "offline"
    detections: tuple = ()
    series: dict | None = None
    warnings: tuple = ()


def write_mcap(path: Path, trace: ImuTrace) -> None:
    write_detection_mcap(path, trace, _NoDetections())


def write_csv(path: Path, trace: ImuTrace, *, accel_unit: str = "g", motor: bool = True) -> None:
    """CSV with units in the header: ``ax(g)`` or ``ax [m/s^2]`` style."""
    if accel_unit == "g":
        heads = ["time(s)", "ax(g)", "ay(g)", "az(g)", "wx(deg/s)", "wy(deg/s)", "wz(deg/s)"]
        a_scale, w_scale = 1 / STANDARD_GRAVITY, 180 / math.pi
    else:
        heads = ["t [s]", "ax [m/s^2]", "ay [m/s^2]", "az [m/s^2]"]
        heads += ["gyro_x [rad/s]", "gyro_y [rad/s]", "gyro_z [rad/s]"]
        a_scale, w_scale = 1.0, 1.0
    if motor:
        heads.append("u_m")
    columns = [trace.t[:, np.newaxis], trace.accel * a_scale, trace.gyro * w_scale]
    if motor:
        columns.append(trace.motor[:, np.newaxis])
    rows = np.column_stack(columns).astype(float).tolist()  # Python floats, for repr
    lines = [",".join(heads), *(",".join(map(repr, row)) for row in rows)]
    path.write_text("\n".join(lines) + "\n")


def write_witmotion_txt(path: Path, trace: ImuTrace) -> None:
    """The PC recorder's layout: Chiptime (date and time) then g, deg/s, deg columns."""
    head = "Chiptime  ax(g)  ay(g)  az(g)  wx(deg/s)  wy(deg/s)  wz(deg/s)"
    head += "  AngleX(deg)  AngleY(deg)  AngleZ(deg)  T(°)"
    lines = ["Device: WT0001 (HWT905)", head]
    for k in range(trace.n):
        ms = 250 + round(trace.t[k] * 1000)
        stamp = f"2024-5-10 12:30:{ms // 1000:02d}.{ms % 1000:03d}"
        vals = [float(v) / STANDARD_GRAVITY for v in trace.accel[k]]
        vals += [math.degrees(float(v)) for v in trace.gyro[k]]
        vals += [math.degrees(float(v)) for v in trace.angles[k]]
        lines.append("  ".join([stamp, *(repr(v) for v in vals), "25.3"]))
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")


def witmotion_bytes(trace: ImuTrace) -> bytes:
    return b"".join(
        encode_sample(trace.accel[k], trace.gyro[k], trace.angles[k]) for k in range(trace.n)
    )


def write_witmotion_bin(path: Path, trace: ImuTrace) -> None:
    path.write_bytes(witmotion_bytes(trace))


# --- round trips ---------------------------------------------------------------------------


@pytest.fixture
def trace(rng) -> ImuTrace:
    return synthetic_trace(rng)


@pytest.fixture
def all_formats(tmp_path, trace) -> dict[str, ImuTrace]:
    """The synthetic trace written in every format and read back."""
    return read_all_formats(tmp_path, trace)


LSB_ACCEL = DEFAULT_SCALES.accel_lsb
LSB_GYRO = DEFAULT_SCALES.gyro_lsb


def test_every_format_reads_back_the_same_trace(all_formats, trace):
    for name, got in all_formats.items():
        assert got.n == trace.n, name
        np.testing.assert_allclose(got.t, trace.t, rtol=0, atol=1e-9, err_msg=name)
        np.testing.assert_allclose(got.accel, trace.accel, rtol=1e-12, atol=1e-12, err_msg=name)
        np.testing.assert_allclose(got.gyro, trace.gyro, rtol=1e-12, atol=1e-13, err_msg=name)
        np.testing.assert_array_equal(got.motor, trace.motor, err_msg=name)
        assert not got.motor_inferred, name
        assert got.meta["warnings"] == [], (name, got.meta["warnings"])
    for name in ("mcap", "witmotion-txt", "witmotion-bin"):
        np.testing.assert_allclose(all_formats[name].angles, trace.angles, atol=1e-12)
    # the binary path is exact to the register: no more than float rounding from the source
    assert np.abs(all_formats["witmotion-bin"].accel - trace.accel).max() < 1e-3 * LSB_ACCEL


def test_formats_are_detected_from_content(tmp_path, trace):
    write_mcap(tmp_path / "a.data", trace)
    write_csv(tmp_path / "b.txt", trace)
    write_witmotion_txt(tmp_path / "c.csv", trace)
    write_witmotion_bin(tmp_path / "d.capture", trace)
    assert detect_format(tmp_path / "a.data") == "mcap"
    assert detect_format(tmp_path / "b.txt") == "csv"
    assert detect_format(tmp_path / "c.csv") == "witmotion-txt"
    assert detect_format(tmp_path / "d.capture") == "witmotion-bin"
    opts = ReadOptions(motor_on_s=MOTOR_ON, motor_off_s=MOTOR_OFF)
    assert read_trace(tmp_path / "d.capture", "auto", opts).meta["format"] == "witmotion-bin"


def quantised_collision_trace(seed: int = 1) -> ImuTrace:
    """The detector tests' collision scenario (src/detector/estimation/synthetic.py), on
    register counts."""
    from _synthetic import collision_trace

    tr = collision_trace(np.random.default_rng(seed), t_c=8.0).trace
    s = DEFAULT_SCALES
    return ImuTrace(
        t=tr.t,
        accel=quantise(tr.accel, s.accel_lsb),
        gyro=quantise(tr.gyro, s.gyro_lsb),
        angles=quantise(tr.angles, s.angle_lsb),
        motor=tr.motor,
        source="collision",
    )


def read_all_formats(directory: Path, trace: ImuTrace) -> dict[str, ImuTrace]:
    """Write ``trace`` in every format under ``directory`` and read each back."""
    on_samples = np.flatnonzero(trace.motor > 0)
    on = float(trace.t[on_samples[0]])
    off = float(trace.t[on_samples[-1]]) + 0.5 * DT  # on <= t < off: the same samples
    on_off = {"motor_on_s": on, "motor_off_s": off}
    write_mcap(directory / "t.mcap", trace)
    write_csv(directory / "g.csv", trace, accel_unit="g")
    write_csv(directory / "si.csv", trace, accel_unit="m/s^2")
    write_witmotion_txt(directory / "w.txt", trace)
    write_witmotion_bin(directory / "w.bin", trace)
    return {
        "mcap": read_mcap(directory / "t.mcap"),
        "csv-g": read_csv(directory / "g.csv"),
        "csv-si": read_csv(directory / "si.csv"),
        "witmotion-txt": read_witmotion_txt(directory / "w.txt", **on_off),
        "witmotion-bin": read_witmotion_bin(directory / "w.bin", **on_off),
    }


@pytest.mark.parametrize("method", ["paper", "beta-threshold", "accel-threshold", "cusum"])
def test_every_format_gives_the_same_detector_result(tmp_path, method):
    from detector import pipeline

    trace = quantised_collision_trace()
    traces = read_all_formats(tmp_path, trace)
    for name, tr in traces.items():
        np.testing.assert_array_equal(tr.motor, trace.motor, err_msg=name)
    results = {
        name: pipeline.detect(tr, method=method, wavelet="paul", mode="offline")
        for name, tr in traces.items()
    }
    ref = results["mcap"]
    if method == "paper":
        assert ref.detections, "the collision scenario should give a detection"
    for name, res in results.items():
        assert len(res.detections) == len(ref.detections), name
        for d, r in zip(res.detections, ref.detections, strict=True):
            assert d.t_collision_s == pytest.approx(r.t_collision_s, abs=1e-6), name
            assert d.strength == pytest.approx(r.strength, rel=1e-6, abs=1e-9), name
        for key in ("a_x_hat", "beta_hat"):
            np.testing.assert_allclose(
                res.series[key], ref.series[key], rtol=1e-6, atol=1e-9, err_msg=f"{name} {key}"
            )


def test_every_format_gives_the_same_paper_detector_result(tmp_path):
    from detector.decision.paper_rule import PaperDetector

    traces = read_all_formats(tmp_path, quantised_collision_trace())
    results = {name: PaperDetector().detect(tr) for name, tr in traces.items()}
    ref = results["mcap"]
    assert ref.detections, "the collision scenario should give a detection"
    for name, res in results.items():
        assert len(res.detections) == len(ref.detections), name
        for d, r in zip(res.detections, ref.detections, strict=True):
            assert d.t_collision_s == pytest.approx(r.t_collision_s, abs=1e-9), name
            assert d.strength == pytest.approx(r.strength, rel=1e-9), name


# --- CSV headers and units -------------------------------------------------------------------


def _csv(path: Path, header: str, rows: list[str]) -> Path:
    path.write_text(header + "\n" + "\n".join(rows) + "\n")
    return path


def _rows(n: int = 400, *, dt: float = DT, cols: int = 6, t0: float = 0.0) -> list[str]:
    vals = ",".join(["0.5"] * cols)
    return [f"{t0 + k * dt!r},{vals}" for k in range(n)]


HEADER_G = "t(s),ax(g),ay(g),az(g),wx(deg/s),wy(deg/s),wz(deg/s)"


def test_csv_units_convert(tmp_path):
    got = read_csv(_csv(tmp_path / "a.csv", HEADER_G, _rows()), motor_on_s=1.0)
    np.testing.assert_allclose(got.accel, 0.5 * STANDARD_GRAVITY)
    np.testing.assert_allclose(got.gyro, math.radians(0.5))
    header_ms = "time [ms],acc_x [m/s2],acc_y [m/s2],acc_z [m/s2],gx (rad/s),gy (rad/s),gz (rad/s)"
    rows = [f"{k * 50},1,2,3,4,5,6" for k in range(400)]
    got = read_csv(_csv(tmp_path / "b.csv", header_ms, rows), motor_on_s=1.0)
    np.testing.assert_allclose(got.t[-1], 399 * 0.05)
    np.testing.assert_allclose(got.accel[0], [1, 2, 3])
    np.testing.assert_allclose(got.gyro[0], [4, 5, 6])


def test_csv_missing_unit_is_an_error_naming_the_column(tmp_path):
    path = _csv(tmp_path / "a.csv", "t(s),ax,ay(g),az(g)", _rows(cols=3))
    with pytest.raises(ReadError, match=r"column 'ax' has no unit"):
        read_csv(path)
    got = read_csv(path, units="accel=g", motor_on_s=1.0)
    np.testing.assert_allclose(got.accel, 0.5 * STANDARD_GRAVITY)
    assert any("no gyro columns" in w for w in got.meta["warnings"])


def test_csv_unknown_unit(tmp_path):
    path = _csv(tmp_path / "a.csv", "t(s),ax(furlong),ay(g),az(g)", _rows(cols=3))
    with pytest.raises(ReadError, match=r"unknown unit 'furlong' in column 'ax\(furlong\)'"):
        read_csv(path)
    with pytest.raises(ReadError, match="unknown accel unit 'parsec'"):
        read_csv(_csv(tmp_path / "b.csv", "t(s),ax,ay,az", _rows(cols=3)), units="accel=parsec")


def test_csv_without_time_column(tmp_path):
    path = _csv(tmp_path / "a.csv", "ax(g),ay(g),az(g)", ["1,2,3"] * 400)
    with pytest.raises(ReadError, match="no time column"):
        read_csv(path)


def test_csv_without_accel_column(tmp_path):
    path = _csv(tmp_path / "a.csv", "t(s),wx(deg/s),wy(deg/s),wz(deg/s)", _rows(cols=3))
    with pytest.raises(ReadError, match="no accelerometer column for axis x, y, z"):
        read_csv(path)


def test_nan_rows(tmp_path):
    rows = _rows()
    rows[123] = f"{123 * DT!r},0.5,nan,0.5,0.5,0.5,0.5"
    with pytest.raises(ReadError, match=r"NaN or infinite accel at sample 123 \(t = 6.150 s\)"):
        read_csv(_csv(tmp_path / "a.csv", HEADER_G, rows))
    rows = _rows()
    rows[5] = f"{5 * DT!r},0.5,0.5,0.5,,0.5,0.5"  # an empty cell is missing data too
    with pytest.raises(ReadError, match="NaN or infinite gyro at sample 5"):
        read_csv(_csv(tmp_path / "b.csv", HEADER_G, rows))


def test_non_monotonic_time(tmp_path):
    rows = _rows()
    rows[50], rows[51] = rows[51], rows[50]
    with pytest.raises(ReadError, match=r"timestamps go backwards at sample 51 \(t = 2.500 s\)"):
        read_csv(_csv(tmp_path / "a.csv", HEADER_G, rows))


def test_duplicated_time(tmp_path):
    rows = _rows()
    rows[60] = rows[59]
    with pytest.raises(ReadError, match="duplicated timestamp at sample 60"):
        read_csv(_csv(tmp_path / "a.csv", HEADER_G, rows))


def test_too_short_for_the_wavelet_bands(tmp_path):
    with pytest.raises(ReadError, match=r"trace is 9.95 s long \(200 samples\).*16 s"):
        read_csv(_csv(tmp_path / "a.csv", HEADER_G, _rows(200)))


def test_gap_longer_than_the_limit(tmp_path):
    rows = _rows(300) + _rows(200, t0=300 * DT + 1.0)
    with pytest.raises(ReadError, match=r"gap of 1.050 s after sample 299 .* 0.5 s limit"):
        read_csv(_csv(tmp_path / "a.csv", HEADER_G, rows))
    relaxed = CheckLimits(max_gap_s=2.0)
    got = read_csv(_csv(tmp_path / "b.csv", HEADER_G, rows), limits=relaxed, motor_on_s=1.0)
    assert any("resampled" in w for w in got.meta["warnings"])


def test_irregular_timestamps_are_resampled_with_a_warning(tmp_path, rng):
    n = 400
    t = np.arange(n) * DT + rng.uniform(-0.01, 0.01, n)
    t[0] = 0.0
    rows = [f"{float(t[k])!r},{0.02 * float(t[k])!r},0,1,0,0,0" for k in range(n)]
    got = read_csv(_csv(tmp_path / "a.csv", HEADER_G, rows), motor_on_s=1.0)
    np.testing.assert_allclose(np.diff(got.t), DT, atol=1e-9)
    warning = next(w for w in got.meta["warnings"] if w.startswith("resampled"))
    assert "400 samples" in warning and "max jitter" in warning
    # data linear in time stays exactly on its line under linear interpolation
    np.testing.assert_allclose(got.accel[:, 0], 0.02 * STANDARD_GRAVITY * got.t, atol=1e-12)
    assert got.t[-1] <= t[-1] < got.t[-1] + DT  # the grid covers the data, no extrapolation


def test_clipped_samples_give_a_warning(tmp_path):
    rows = _rows()
    rows[10] = f"{10 * DT!r},16.0,0.5,0.5,0.5,0.5,0.5"
    rows[11] = f"{11 * DT!r},0.5,0.5,0.5,0.5,-2000,0.5"
    got = read_csv(_csv(tmp_path / "a.csv", HEADER_G, rows), motor_on_s=1.0)
    joined = " | ".join(got.meta["warnings"])
    assert "1 accel samples at full scale (clipped), first at sample 10" in joined
    assert "1 gyro samples at full scale (clipped), first at sample 11" in joined


def test_empty_files(tmp_path):
    for name in ("e.csv", "e.mcap", "e.txt", "e.bin"):
        (tmp_path / name).write_bytes(b"")
    with pytest.raises(ReadError, match=r"e\.csv: empty file"):
        read_csv(tmp_path / "e.csv")
    with pytest.raises(ReadError, match=r"e\.mcap: empty file"):
        read_mcap(tmp_path / "e.mcap")
    with pytest.raises(ReadError, match=r"e\.txt: empty file"):
        read_witmotion_txt(tmp_path / "e.txt")
    with pytest.raises(ReadError, match=r"e\.bin: empty file"):
        read_witmotion_bin(tmp_path / "e.bin")
    with pytest.raises(ReadError, match="empty file"):
        read_trace(tmp_path / "e.bin")


def test_missing_file(tmp_path):
    with pytest.raises(ReadError, match="cannot open"):
        read_csv(tmp_path / "nope.csv")


# --- MCAP bad inputs ----------------------------------------------------------------------


def test_not_an_mcap(tmp_path):
    path = tmp_path / "x.mcap"
    path.write_text("t,ax\n0,1\n")
    with pytest.raises(ReadError, match=r"x.mcap: not an MCAP file \(bad magic bytes\)"):
        read_mcap(path)


def test_truncated_mcap(tmp_path, trace):
    path = tmp_path / "t.mcap"
    write_mcap(path, trace)
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(ReadError, match=r"t\.mcap: truncated or corrupt MCAP file"):
        read_mcap(path)


def test_mcap_without_imu_channel(tmp_path):
    from mcap_ros2.writer import Writer

    from detector.io import ros2_msgs

    path = tmp_path / "noimu.mcap"
    with open(path, "wb") as f:
        w = Writer(f)
        schema = w.register_msgdef(ros2_msgs.FLOAT64, ros2_msgs.DEFINITIONS[ros2_msgs.FLOAT64])
        w.write_message("/motor/command", schema, {"data": 1.0}, log_time=0)
        w.finish()
    with pytest.raises(
        ReadError,
        match=r"noimu.mcap: no sensor_msgs/msg/Imu channel; "
        r"channels: /motor/command \(std_msgs/msg/Float64\)",
    ):
        read_mcap(path)


def test_mcap_with_two_imu_channels_and_no_topic(tmp_path, trace):
    from mcap_ros2.writer import Writer

    from detector.io import ros2_msgs

    path = tmp_path / "two.mcap"
    with open(path, "wb") as f:
        w = Writer(f)
        schema = w.register_msgdef(ros2_msgs.IMU, ros2_msgs.DEFINITIONS[ros2_msgs.IMU])
        for topic in ("/left/imu", "/right/imu"):
            w.write_message(topic, schema, {"header": {"frame_id": "imu"}}, log_time=0)
        w.finish()
    with pytest.raises(ReadError, match=r"several Imu channels \(/left/imu, /right/imu\).*--topic"):
        read_mcap(path)
    with pytest.raises(ReadError, match=r"no sensor_msgs/msg/Imu topic '/imu'"):
        read_mcap(path, topic="/imu")


def test_mcap_resampled_when_a_rate_is_asked(tmp_path, trace):
    write_mcap(tmp_path / "t.mcap", trace)
    got = read_mcap(tmp_path / "t.mcap", dt=0.1)
    assert got.n == 200
    np.testing.assert_allclose(got.accel[::1], trace.accel[::2], atol=1e-12)
    assert any("resampled" in w for w in got.meta["warnings"])


# --- sensor mounting ------------------------------------------------------------------------


def test_mount_maps_sensor_axes_to_robot_axes(tmp_path, trace):
    write_mcap(tmp_path / "t.mcap", trace)
    mount = parse_mount("x=-y, y=x, z=z")  # sensor turned 90 deg about Z
    got = read_mcap(tmp_path / "t.mcap", mount=mount)
    np.testing.assert_array_equal(got.accel[:, 0], -trace.accel[:, 1])
    np.testing.assert_array_equal(got.accel[:, 1], trace.accel[:, 0])
    np.testing.assert_array_equal(got.gyro[:, 2], trace.gyro[:, 2])
    assert got.meta["mount"] == "x=-y,y=x,z=z"
    # the angles are those of the robot frame: R_wr = R_ws M^T, yaw shifted by 90 deg
    from scipy.spatial.transform import Rotation

    r_ws = Rotation.from_euler("ZYX", trace.angles[:, ::-1])
    r_wr = Rotation.from_euler("ZYX", got.angles[:, ::-1])
    np.testing.assert_allclose(
        (r_ws.inv() * r_wr).as_matrix(), np.broadcast_to(mount.matrix.T, (trace.n, 3, 3)), atol=1e-9
    )


@pytest.mark.parametrize(
    ("spec", "message"),
    [
        ("x=y,y=y,z=z", "uses a sensor axis twice"),
        ("x=x,y=y", "must give all of x, y and z"),
        ("x=-x,y=y,z=z", "mirror image"),
        ("x=q,y=y,z=z", "bad mount item 'x=q'"),
        ("x=x,x=y,z=z", "gives robot axis x twice"),
    ],
)
def test_bad_mount_specs(spec, message):
    with pytest.raises(ReadError, match=message):
        parse_mount(spec)


# --- WitMotion text variants ----------------------------------------------------------------


def test_witmotion_tab_separated_with_decimal_commas_and_clock_only(tmp_path):
    head = "Time\tax(g)\tay(g)\taz(g)\twx(deg/s)\twy(deg/s)\twz(deg/s)\tAngleX(deg)\tAngleY(deg)"
    head += "\tAngleZ(deg)\tT(°)"
    lines = [head]
    for k in range(400):
        ms = round((86399.0 - 5.0) * 1000) + k * 50  # crosses midnight
        sec = (ms // 1000) % 86400
        clock = f"{sec // 3600:02d}:{sec // 60 % 60:02d}:{sec % 60:02d}.{ms % 1000:03d}"
        lines.append("\t".join([clock, "0,5", "0", "1", "2,5", "0", "0", "1", "2", "3", "25,1"]))
    path = tmp_path / "w.txt"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    got = read_witmotion_txt(path, motor_on_s=1.0)
    np.testing.assert_allclose(np.diff(got.t), DT, atol=1e-6)
    np.testing.assert_allclose(got.accel[0], [0.5 * STANDARD_GRAVITY, 0, STANDARD_GRAVITY])
    np.testing.assert_allclose(got.gyro[0, 0], math.radians(2.5))
    np.testing.assert_allclose(got.angles[0], np.radians([1, 2, 3]), atol=1e-12)
    assert got.t0_stamp_s == pytest.approx(86394.0)


def test_witmotion_time_seconds_column(tmp_path):
    lines = ["Time(s) ax(g) ay(g) az(g) wx(deg/s) wy(deg/s) wz(deg/s)"]
    lines += [f"{k * DT:.3f} 0 0 1 0 0 0" for k in range(400)]
    path = tmp_path / "w.txt"
    path.write_text("\n".join(lines))
    got = read_witmotion_txt(path, motor_on_s=1.0)
    assert got.angles is None
    np.testing.assert_allclose(got.t[-1], 399 * DT)


def test_witmotion_text_without_header(tmp_path):
    path = tmp_path / "w.txt"
    path.write_text("hello\nworld\n")
    with pytest.raises(ReadError, match="no WitMotion header"):
        read_witmotion_txt(path)


def test_witmotion_bad_clock(tmp_path):
    lines = ["Chiptime\tax(g)\tay(g)\taz(g)", "12:00:00.000\t0\t0\t1", "12:00:0x.050\t0\t0\t1"]
    path = tmp_path / "w.txt"
    path.write_text("\n".join(lines))
    with pytest.raises(ReadError, match=r"line 3: bad time '12:00:0x.050' in column 'Chiptime'"):
        read_witmotion_txt(path)


def test_given_motor_times_override_a_recorded_command_with_a_warning(tmp_path, trace):
    write_csv(tmp_path / "m.csv", trace)  # u_m column: on 2..14 s
    got = read_csv(tmp_path / "m.csv", motor_on_s=3.0, motor_off_s=10.0)
    np.testing.assert_array_equal(got.motor, ((got.t >= 3.0) & (got.t < 10.0)).astype(float))
    assert "the given motor on/off times override the recorded command" in got.meta["warnings"]
    same = read_csv(tmp_path / "m.csv", motor_on_s=MOTOR_ON, motor_off_s=MOTOR_OFF)
    assert same.meta["warnings"] == []


def test_witmotion_newer_recorder_layout(tmp_path):
    # WitMotion's newer PC software: descriptive names, a PC time and a chip time
    head = [
        "Time", "Device name", "Chip Time()", "Acceleration X(g)", "Acceleration Y(g)",
        "Acceleration Z(g)", "Angular velocity X(°/s)", "Angular velocity Y(°/s)",
        "Angular velocity Z(°/s)", "Angle X(°)", "Angle Y(°)", "Angle Z(°)",
        "Temperature(°C)", "Battery level(%)",
    ]  # fmt: skip
    lines = ["\t".join(head)]
    for k in range(400):
        pc = f"2024-5-10 12:31:{k * 50 // 1000 + 10:02d}.{(k * 50 + 7) % 1000:03d}"  # PC clock
        chip = f"2024-5-10 12:30:{k * 50 // 1000 + 1:02d}.{k * 50 % 1000:03d}"
        values = ["0", "0", "1", "90", "0", "0", "1", "2", "3", "24.5", "90"]
        lines.append("\t".join([pc, "WT5500(e6:01)", chip, *values]))
    path = tmp_path / "new.txt"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    assert detect_format(path) == "witmotion-txt"
    got = read_witmotion_txt(path, motor_on_s=1.0)
    np.testing.assert_allclose(np.diff(got.t), DT, atol=1e-9)  # the chip clock was used
    assert got.t0_stamp_s == pytest.approx(1715344201.0)  # 12:30:01, the chip clock
    np.testing.assert_allclose(got.gyro[0], [math.pi / 2, 0, 0])
    np.testing.assert_allclose(got.angles[0], np.radians([1, 2, 3]), atol=1e-12)


def test_motor_inferred_from_the_vibration_level(tmp_path, trace):
    write_csv(tmp_path / "nomotor.csv", trace, motor=False)
    got = read_csv(tmp_path / "nomotor.csv")
    assert got.motor_inferred
    # the star-wheel pitching is on from 2 s to 14 s: found to the sample
    np.testing.assert_array_equal(got.motor, trace.motor)
    assert "motor command inferred from the vibration level: on 2.00 s, off 14.00 s" in (
        " ".join(got.meta["warnings"])
    )


def test_motor_inference_without_contrast_assumes_on_throughout(rng):
    from detector.io.checks import infer_motor

    t = np.arange(400) * DT
    est = infer_motor(t, rng.normal(size=(400, 3)), rng.normal(size=(400, 3)))
    np.testing.assert_array_equal(est.motor, np.ones(400))
    assert "no clear motor start/stop" in est.warning
