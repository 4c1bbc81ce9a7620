"""``paddysim detect``: output formats, exit codes, no partial outputs.

The CLI's plumbing is tested with stand-ins for ``detector.pipeline.detect`` and ``plot``
(fast and exact; monkeypatched attributes); the end-to-end tests use the real ones.
"""

from __future__ import annotations

import json
import types
from dataclasses import dataclass, field

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from detector import pipeline
from detector.io.mcap_reader import read_mcap
from paddysim.cli import main
from test_readers import (
    MOTOR_OFF,
    MOTOR_ON,
    synthetic_trace,
    write_csv,
    write_mcap,
    write_witmotion_bin,
)

#: Every JSON output names the code and engine it came from (issue 25).
JSON_KEYS = {
    "file",
    "method",
    "wavelet",
    "mode",
    "t0_stamp_s",
    "detections",
    "warnings",
    "provenance",
}
#: Online runs on a file also carry the stranded-now output (issue 18).
ONLINE_JSON_KEYS = JSON_KEYS | {"t_stranded_s"}
DETECTION_KEYS = {"t_collision_s", "t_decision_s", "strength"}
#: Online detections also carry the stranding risk (issue 9) and which model gave it
#: (issue 18).
ONLINE_DETECTION_KEYS = DETECTION_KEYS | {"p_stranded", "t_risk_s", "risk_uses_wheels"}


@dataclass(frozen=True, kw_only=True)
class FakeDetection:
    t_collision_s: float
    t_decision_s: float
    strength: float


@dataclass(frozen=True, kw_only=True)
class FakeResult:
    method: str
    wavelet: str
    mode: str
    detections: tuple
    estimates: object = None
    series: dict = field(default_factory=dict)
    warnings: tuple = ()


@pytest.fixture
def fake_pipeline(monkeypatch):
    """``detector.pipeline.detect`` and ``plot`` replaced by stand-ins recording their
    calls; one detection at 7.0 s."""
    calls: list[dict] = []
    fake = types.SimpleNamespace(calls=calls, fail_plot=False)

    def detect(
        trace, *, method, wavelet, mode, model=None, decision=None, use_gyro=None, profile=None
    ):
        calls.append({"trace": trace, "method": method, "wavelet": wavelet, "mode": mode})
        t_dec = 10.0 if mode == "online" else float(trace.t[-1])
        det = FakeDetection(t_collision_s=7.0, t_decision_s=t_dec, strength=-2.5)
        series = {"t": trace.t, "a_x_hat": trace.accel[:, 0], "beta_hat": np.zeros(trace.n)}
        return FakeResult(
            method=method,
            wavelet=wavelet,
            mode=mode,
            detections=(det,),
            series=series,
            warnings=("pipeline says hi",),
        )

    def plot(result, trace, out_path, *, t_contact_s=None):
        calls.append({"plot": out_path, "t_contact_s": t_contact_s})
        with open(out_path, "wb") as f:
            f.write(b"\x89PNG\r\n\x1a\n fake")
        if fake.fail_plot:
            raise RuntimeError("plot failed half-way")

    monkeypatch.setattr(pipeline, "detect", detect)
    monkeypatch.setattr(pipeline, "plot", plot)
    return fake


@pytest.fixture
def mcap_file(tmp_path, rng):
    path = tmp_path / "run.mcap"
    write_mcap(path, synthetic_trace(rng))
    return path


def test_json_output_has_exactly_the_documented_keys(mcap_file, fake_pipeline, capsys):
    argv = ["detect", str(mcap_file), "--json", "--wavelet", "morlet", "--mode", "online"]
    code = main([*argv, "--method", "paper"])
    out, err = capsys.readouterr()
    assert code == 0
    assert err == ""
    doc = json.loads(out)  # exactly one JSON object
    assert set(doc) == ONLINE_JSON_KEYS
    assert doc["t_stranded_s"] is None  # no wheel channels in this recording
    assert doc["file"] == str(mcap_file)
    assert (doc["method"], doc["wavelet"], doc["mode"]) == ("paper", "morlet", "online")
    assert doc["t0_stamp_s"] == 0.0
    (det,) = doc["detections"]
    assert set(det) == ONLINE_DETECTION_KEYS  # online: with the stranding risk
    assert {k: det[k] for k in DETECTION_KEYS} == {
        "t_collision_s": 7.0,
        "t_decision_s": 10.0,
        "strength": -2.5,
    }
    assert doc["warnings"] == ["pipeline says hi"]
    call = fake_pipeline.calls[0]
    assert (call["method"], call["wavelet"], call["mode"]) == ("paper", "morlet", "online")


@pytest.mark.parametrize(
    ("mode", "expected"),
    [("offline", "paper"), ("online", pipeline.DEFAULT_ONLINE_METHOD)],
)
def test_default_method_depends_on_the_mode(mcap_file, fake_pipeline, capsys, mode, expected):
    assert main(["detect", str(mcap_file), "--json", "--mode", mode]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["method"] == expected and fake_pipeline.calls[0]["method"] == expected
    keys = ONLINE_DETECTION_KEYS if mode == "online" else DETECTION_KEYS
    assert set(doc["detections"][0]) == keys


def test_human_output_lists_detections_and_a_verdict(mcap_file, fake_pipeline, capsys):
    assert main(["detect", str(mcap_file), "--mode", "online"]) == 0
    out, err = capsys.readouterr()
    lines = out.strip().splitlines()
    assert "400 samples" in lines[0] and "20.0 Hz" in lines[0]
    assert "collision at 7.00 s, decided at 10.00 s, strength -2.5" in out
    assert lines[-1] == "verdict: collision detected at 7.00 s"
    assert err == "paddysim: warning: pipeline says hi\n"


def test_options_reach_the_reader(tmp_path, rng, fake_pipeline, capsys):
    trace = synthetic_trace(rng)
    path = tmp_path / "w.bin"
    write_witmotion_bin(path, trace)
    argv = ["detect", str(path), "--json", "--motor-on", "2", "--motor-off", "14"]
    assert main([*argv, "--mount", "x=-y,y=x,z=z", "--rate", "20"]) == 0
    seen = fake_pipeline.calls[0]["trace"]
    np.testing.assert_allclose(seen.accel[:, 0], -trace.accel[:, 1], atol=1e-12)
    np.testing.assert_array_equal(seen.motor, trace.motor)
    assert seen.meta["format"] == "witmotion-bin"
    csv = tmp_path / "nounits.csv"
    csv.write_text("t(s),ax,ay,az\n" + "".join(f"{k * 0.05!r},0,0,1\n" for k in range(400)))
    capsys.readouterr()
    code = main(["detect", str(csv), "--units", "accel=g", "--motor-on", "1", "--json"])
    assert code == 0
    seen = fake_pipeline.calls[1]["trace"]
    np.testing.assert_allclose(seen.accel[0], [0, 0, 9.80665])


def test_write_mcap_holds_input_estimates_and_detections(mcap_file, tmp_path, fake_pipeline):
    out = tmp_path / "out.mcap"
    assert main(["detect", str(mcap_file), "--write-mcap", str(out), "--json"]) == 0
    topics: dict[str, list] = {}
    with open(out, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _s, channel, message, msg in reader.iter_decoded_messages():
            topics.setdefault(channel.topic, []).append((message.log_time, msg))
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
    assert {"/imu", "/motor/command", "/detector/a_x_hat", "/detector/beta_hat"} <= set(topics)
    dets = topics["/detector/detections"]
    assert len(dets) == 1
    assert dets[0][1].t_collision_s == 7.0 and dets[0][1].method == "paper"  # a typed message
    assert dets[0][0] == round(19.95 * 1e9)  # logged at the decision time
    assert topics["/detector/collision_time"][0][1].data == 7.0
    assert meta["detector.run"]["method"] == "paper"
    # the input re-encoded is the input
    np.testing.assert_array_equal(read_mcap(out).accel, read_mcap(mcap_file).accel)


def test_trial_file_ground_truth_reaches_the_plot_and_the_output(
    tmp_path, rng, fake_pipeline, capsys
):
    from paddysim.trial.mcap_file import write_trial_mcap
    from test_recording import synthetic_trial

    path = tmp_path / "trial.mcap"
    write_trial_mcap(path, synthetic_trial(rng))  # t_contact_s = 5.25 s
    assert main(["detect", str(path), "--plot", str(tmp_path / "f.png")]) == 0
    out = capsys.readouterr().out
    assert out.splitlines()[-2] == "ground truth (paddysim.trial): contact at 5.25 s"
    assert out.splitlines()[-1].startswith("verdict: ")
    assert fake_pipeline.calls[-1]["t_contact_s"] == 5.25


def test_plot_is_written_atomically(mcap_file, tmp_path, fake_pipeline, capsys):
    out = tmp_path / "fig.png"
    assert main(["detect", str(mcap_file), "--plot", str(out)]) == 0
    assert out.read_bytes().startswith(b"\x89PNG")
    fake_pipeline.fail_plot = True
    out2 = tmp_path / "fig2.png"
    assert main(["detect", str(mcap_file), "--plot", str(out2)]) == 1
    _out, err = capsys.readouterr()
    assert "internal error: RuntimeError: plot failed half-way" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fig.png", "run.mcap"]


def _run(argv) -> int:
    try:
        return main(argv)
    except SystemExit as exc:  # argparse's own usage errors
        return int(exc.code)


def _assert_usage_error(capsys, argv, message) -> None:
    code = _run(argv)
    out, err = capsys.readouterr()
    assert code == 2, err
    assert out == ""
    assert err.count("\n") == 1 and err.startswith("paddysim: error: "), err
    assert "Traceback" not in err
    assert message in err, err


@pytest.mark.parametrize(
    ("content", "name", "message"),
    [
        (b"", "empty.mcap", "empty.mcap: empty file"),
        (b"hello, world\n", "x.mcap", "not an MCAP file"),
        (b"ax(g),ay(g),az(g)\n1,2,3\n", "a.csv", "no time column"),
        (b"t(s),ax(zz),ay(g),az(g)\n0,1,2,3\n", "b.csv", "unknown unit 'zz' in column 'ax(zz)'"),
        (b"t(s),ax(g),ay(g),az(g)\n0,1,2,3\n0.05,1,2,3\n", "c.csv", "trace is 0.05 s long"),
    ],
)
def test_bad_input_exits_2_with_one_line_and_no_outputs(
    tmp_path, fake_pipeline, capsys, content, name, message
):
    path = tmp_path / name
    path.write_bytes(content)
    plot, bag = tmp_path / "fig.png", tmp_path / "out.mcap"
    argv = ["detect", str(path), "--plot", str(plot), "--write-mcap", str(bag)]
    _assert_usage_error(capsys, argv, message)
    assert not plot.exists() and not bag.exists()
    assert [p.name for p in tmp_path.iterdir()] == [name]
    assert fake_pipeline.calls == []


def test_usage_errors(tmp_path, mcap_file, fake_pipeline, capsys):
    f = str(mcap_file)
    _assert_usage_error(capsys, ["detect"], "give either a FILE or --serial PORT")
    _assert_usage_error(capsys, ["detect", f, "--serial", "/dev/null"], "either a FILE or")
    _assert_usage_error(capsys, ["detect", str(tmp_path / "nope.csv")], "no such file")
    _assert_usage_error(capsys, ["detect", f, "--mount", "x=x,y=x,z=z"], "sensor axis twice")
    _assert_usage_error(
        capsys, ["detect", f, "--motor-on", "5", "--motor-off", "3"], "must be after --motor-on"
    )
    _assert_usage_error(capsys, ["detect", f, "--rate", "-1"], "--rate must be a positive")
    _assert_usage_error(
        capsys, ["detect", f, "--plot", str(tmp_path / "no" / "f.png")], "does not exist"
    )
    _assert_usage_error(capsys, ["detect", f, "--plot", str(tmp_path / "f.jpg")], "end in .png")
    _assert_usage_error(capsys, ["detect", f, "--topic", "/nope"], "no sensor_msgs/msg/Imu topic")
    _assert_usage_error(capsys, ["detect", f, "--method", "magic"], "invalid choice: 'magic'")
    assert fake_pipeline.calls == []


def test_serial_port_that_does_not_exist(tmp_path, capsys):
    port = str(tmp_path / "ttyUSB9")
    _assert_usage_error(capsys, ["detect", "--serial", port], f"cannot open serial port {port}")


# --- the real pipeline ------------------------------------------------------------------------


@pytest.mark.parametrize("method", ["paper", "beta-threshold", "accel-threshold", "cusum"])
def test_real_pipeline_end_to_end(tmp_path, rng, capsys, method):
    path = tmp_path / "run.csv"
    write_csv(path, synthetic_trace(rng))
    out = tmp_path / "out.mcap"
    argv = ["detect", str(path), "--json", "--method", method, "--write-mcap", str(out)]
    assert main(argv) == 0
    doc = json.loads(capsys.readouterr().out)
    assert set(doc) == JSON_KEYS and doc["method"] == method
    for d in doc["detections"]:
        assert set(d) == DETECTION_KEYS
        assert MOTOR_ON <= d["t_collision_s"] <= MOTOR_OFF + 4.0
    assert read_mcap(out).n == 400
