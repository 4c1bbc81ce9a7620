"""Tests of detector.spectral.figures: the Fig. 6 and Fig. 7 PNGs, written atomically."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from matplotlib.figure import Figure
from matplotlib.image import imread

from detector.spectral.figures import plot_collision_analysis, plot_mother_wavelets
from detector.spectral.wavelets import Morlet

DT = 0.05  # s
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def _trace(rng: np.random.Generator, n: int = 360) -> dict[str, np.ndarray]:
    """A synthetic 18 s trial: motor 2-14 s, 1.33 Hz pitching, contact at 6 s."""
    t = np.arange(n) * DT
    driving = (t > 2.0) & (t < 14.0)
    a_x = 0.3 * np.sin(2 * math.pi * 1.33 * t) * driving + 0.05 * rng.standard_normal(n)
    a_x[(t > 6.0) & (t < 6.5)] -= 0.4
    beta = np.where(driving & (t > 6.0), 2.0, 0.0) + 0.02 * rng.standard_normal(n)
    return {
        "t": t,
        "a_x_meas": a_x + 0.1 * rng.standard_normal(n),
        "a_x_hat": a_x,
        "beta_hat": beta,
    }


def _leftovers(directory: Path) -> list[str]:
    return sorted(p.name for p in directory.iterdir())


def test_collision_figure_is_written(tmp_path: Path, rng: np.random.Generator) -> None:
    data = _trace(rng)
    out = tmp_path / "trial.png"
    written = plot_collision_analysis(
        data["t"],
        a_x_meas=data["a_x_meas"],
        a_x_hat=data["a_x_hat"],
        beta_hat=data["beta_hat"],
        out_path=out,
        motor_on_s=2.0,
        motor_off_s=14.0,
        t_contact_s=6.0,
        detections_s=(6.2, 9.0),
        title="h = 50 mm, seed 3",
        figsize_in=(10.0, 7.5),
        dpi=80,
    )
    assert written == out
    assert out.read_bytes()[:8] == PNG_SIGNATURE
    assert out.stat().st_size > 10_000  # a drawn figure, not an empty canvas
    image = imread(out)
    assert image.shape[:2] == (600, 800)  # 7.5 in x 80 dpi, 10 in x 80 dpi
    assert image[..., :3].std() > 0.1  # something is drawn
    assert _leftovers(tmp_path) == ["trial.png"]  # no temporary file left


@pytest.mark.parametrize(
    ("wavelet", "background"), [("morlet", "filtered"), ("mexhat", "tc"), (Morlet(), "tc")]
)
def test_collision_figure_other_wavelets(
    tmp_path: Path, rng: np.random.Generator, wavelet: object, background: str
) -> None:
    data = _trace(rng)
    out = tmp_path / "w.png"
    plot_collision_analysis(
        **data,
        wavelet=wavelet,  # type: ignore[arg-type]
        background=background,
        out_path=out,
        dpi=50,
    )
    assert imread(out).shape[:2] == (450, 600)  # default 12 x 9 in


def test_constant_beta_is_drawn_without_significance(
    tmp_path: Path, rng: np.random.Generator
) -> None:
    """An estimator that never leaves beta = 0 gives a flat column, not a crash."""
    data = _trace(rng)
    data["beta_hat"] = np.zeros_like(data["t"])
    out = tmp_path / "flat.png"
    plot_collision_analysis(**data, out_path=out, dpi=50)
    assert out.stat().st_size > 0


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"beta_hat": np.zeros(100)}, r"beta_hat must have shape \(360,\)"),
        ({"a_x_hat": np.full(360, np.nan)}, r"a_x_hat has a non-finite value \(nan\) at index 0"),
        ({"t": np.arange(360) ** 1.1 * DT}, "uniformly sampled"),
        ({"wavelet": "haar"}, "unknown wavelet 'haar'"),
        ({"beta_band": (0.0, 0.05)}, "holds no scale"),
        ({"background": "pink"}, "unknown background model 'pink'"),
    ],
)
def test_bad_input_leaves_no_file(
    tmp_path: Path, rng: np.random.Generator, change: dict[str, object], message: str
) -> None:
    data: dict[str, object] = dict(_trace(rng))
    data.update(change)
    out = tmp_path / "bad.png"
    with pytest.raises(ValueError, match=message):
        plot_collision_analysis(**data, out_path=out)  # type: ignore[arg-type]
    assert _leftovers(tmp_path) == []


def test_too_short_trace_leaves_no_file(tmp_path: Path, rng: np.random.Generator) -> None:
    data = _trace(rng, n=200)  # 10 s < s_J = 12.8 s
    with pytest.raises(ValueError, match="shorter than the largest scale"):
        plot_collision_analysis(**data, out_path=tmp_path / "short.png")
    assert _leftovers(tmp_path) == []


def test_failure_while_saving_leaves_no_file(
    tmp_path: Path, rng: np.random.Generator, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A failure after part of the PNG is written removes the temporary file."""
    real_savefig = Figure.savefig

    def failing_savefig(self: Figure, fname: object, **kwargs: object) -> None:
        real_savefig(self, fname, **kwargs)  # the temporary file now holds a PNG
        raise OSError("disk full")

    monkeypatch.setattr(Figure, "savefig", failing_savefig)
    out = tmp_path / "trial.png"
    with pytest.raises(OSError, match="disk full"):
        plot_collision_analysis(**_trace(rng), out_path=out, dpi=40)
    assert _leftovers(tmp_path) == []


def test_failure_keeps_an_existing_file(tmp_path: Path, rng: np.random.Generator) -> None:
    out = tmp_path / "trial.png"
    out.write_bytes(b"previous")
    data = _trace(rng)
    data["a_x_hat"] = data["a_x_hat"][:-1]
    with pytest.raises(ValueError, match="a_x_hat must have shape"):
        plot_collision_analysis(**data, out_path=out)
    assert out.read_bytes() == b"previous"
    assert _leftovers(tmp_path) == ["trial.png"]


def test_bad_path(tmp_path: Path, rng: np.random.Generator) -> None:
    with pytest.raises(ValueError, match=r"must end in \.png"):
        plot_collision_analysis(**_trace(rng), out_path=tmp_path / "trial.pdf")
    with pytest.raises(FileNotFoundError, match="output directory does not exist"):
        plot_collision_analysis(**_trace(rng), out_path=tmp_path / "missing" / "t.png")
    assert _leftovers(tmp_path) == []


def test_mother_wavelet_figure(tmp_path: Path) -> None:
    out = tmp_path / "mothers.png"
    assert plot_mother_wavelets(out, figsize_in=(6.0, 8.0), dpi=50) == out
    assert out.read_bytes()[:8] == PNG_SIGNATURE
    assert imread(out).shape[:2] == (400, 300)
    assert _leftovers(tmp_path) == ["mothers.png"]
