"""What the paper's 2-8 s collision peak is in this simulator: the figure and its numbers.

One 50 mm trial in the paper's layout (run-up 0.30 m): around contact, the true forward
acceleration at the IMU (level frame, from the ground truth), the measured X', the a_x
estimates of the paper's two-accelerometer filter (method ``paper``) and of the gyro-aided
filter (method ``paper-gyro``), and gravity's term -g sin(theta) (theta the true pitch,
nose down positive); below, the 2-8 s band power (absolute, m^2/s^4) of the true
acceleration, of X' and of the two estimates.  Prints the numbers docs/detector.md quotes.

    python experiments/plot_paper_filter.py [--seed 19990] [--height-mm 50] [--profile paddysim]

Seed 19990: a training-range seed (10000-19999) that no tuning set uses (documentation only).
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from detector.band_power import band_powers
from detector.fileio import atomic_path
from detector.paper_filter import follow_ratio
from detector.pipeline import detect
from detector.profiles import load_profile
from detector.trace import STANDARD_GRAVITY
from paddysim.physics.imu import quat_to_rpy
from paddysim.physics.trial_config import TrialConfig
from paddysim.trial.run import run_trial

ROOT = Path(__file__).resolve().parents[1]
FIGURE = ROOT / "docs" / "img" / "paper_filter_contact.png"
#: The IMU site in the robot's base frame, m (src/paddysim/models/robot.xml, ``imu_site``).
IMU_OFFSET_M = np.array([0.0, 0.0, 0.11])
#: Window of the figure around contact, s.
WINDOW_S = (-4.0, 6.0)
#: Windows of the level changes printed: mean over [t+0.5, t+2.5] s minus [t-2.5, t-0.5] s.
STEP_GAP_S, STEP_WIDTH_S = 0.5, 2.0


@dataclass(frozen=True, kw_only=True)
class ContactSeries:
    """The series of the figure on the IMU time base (s; m/s^2; rad)."""

    t: np.ndarray
    a_true: np.ndarray  # true forward acceleration at the IMU, level frame, m/s^2
    x_meas: np.ndarray  # measured X' specific force, m/s^2
    a_paper: np.ndarray  # a_x estimate, method paper, m/s^2
    a_gyro: np.ndarray  # a_x estimate, method paper-gyro, m/s^2
    gravity: np.ndarray  # -g sin(theta), m/s^2
    theta: np.ndarray  # true pitch, rad (nose down positive)
    t_contact_s: float
    dt: float


def _rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate body-frame vectors ``v`` (M, 3) into W by unit quaternions ``q`` (w,x,y,z)."""
    w, u = q[:, :1], q[:, 1:]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def contact_series(seed: int, height_mm: float, profile_name: str) -> ContactSeries:
    """Simulate the trial and compute every series of the figure."""
    r = run_trial(TrialConfig(height_m=height_mm * 1e-3), seed)
    if r.summary.t_contact_s is None:
        raise SystemExit(f"seed {seed} at {height_mm:g} mm has no contact")
    gt, imu = r.ground_truth, r.imu
    rpy = quat_to_rpy(gt.quat)
    omega_w = _rotate(gt.quat, gt.angvel)
    r_w = _rotate(gt.quat, np.broadcast_to(IMU_OFFSET_M, gt.angvel.shape).copy())
    v_imu = gt.linvel + np.cross(omega_w, r_w)
    heading = np.column_stack([np.cos(rpy[:, 2]), np.sin(rpy[:, 2])])
    v_fwd = np.sum(v_imu[:, :2] * heading, axis=1)
    a_fwd = np.gradient(v_fwd, gt.t)
    profile = load_profile(profile_name)
    est = {
        m: detect(imu, method=m, profile=profile).series["a_x_hat"] for m in ("paper", "paper-gyro")
    }
    theta = np.interp(imu.t, gt.t, rpy[:, 1])
    return ContactSeries(
        t=imu.t,
        a_true=np.interp(imu.t, gt.t, a_fwd),
        x_meas=imu.accel[:, 0],
        a_paper=est["paper"],
        a_gyro=est["paper-gyro"],
        gravity=-STANDARD_GRAVITY * np.sin(theta),
        theta=theta,
        t_contact_s=float(r.summary.t_contact_s),
        dt=imu.dt,
    )


def level_step(t: np.ndarray, x: np.ndarray, t_event: float) -> float:
    """Mean of ``x`` over [t+0.5, t+2.5] s minus its mean over [t-2.5, t-0.5] s."""
    after = (t > t_event + STEP_GAP_S) & (t <= t_event + STEP_GAP_S + STEP_WIDTH_S)
    before = (t >= t_event - STEP_GAP_S - STEP_WIDTH_S) & (t < t_event - STEP_GAP_S)
    return float(np.mean(x[after]) - np.mean(x[before]))


def band_power(s: ContactSeries) -> dict[str, np.ndarray]:
    """2-8 s band power (Paul) of each acceleration series, absolute, m^2/s^4 (the rule's
    dB re the series' variance, times that variance)."""
    zeros = np.zeros_like(s.t)
    series = {"true a": s.a_true, "X'": s.x_meas, "paper": s.a_paper, "paper-gyro": s.a_gyro}
    return {
        k: 10.0 ** (band_powers(v, zeros, s.dt, wavelet="paul").accel_db / 10.0) * np.var(v)
        for k, v in series.items()
    }


def report(s: ContactSeries, bands: dict[str, np.ndarray]) -> list[str]:
    """The numbers quoted in docs/detector.md."""
    near = (s.t >= s.t_contact_s - 1.0) & (s.t <= s.t_contact_s + 3.0)
    lines = [
        f"contact at {s.t_contact_s:.2f} s",
        f"pitch change across contact: {np.degrees(level_step(s.t, s.theta, s.t_contact_s)):+.1f}"
        " deg (negative: nose up)",
        f"X' step: {level_step(s.t, s.x_meas, s.t_contact_s):+.2f} m/s^2; gravity term step "
        f"{level_step(s.t, s.gravity, s.t_contact_s):+.2f} m/s^2; true a step "
        f"{level_step(s.t, s.a_true, s.t_contact_s):+.3f} m/s^2",
        f"follow ratio RMS(a_x_hat - X')/RMS(X'): paper {follow_ratio(s.a_paper, s.x_meas):.3f}, "
        f"paper-gyro {follow_ratio(s.a_gyro, s.x_meas):.3f}",
        "RMS ratio to X': "
        + ", ".join(
            f"{k} {np.sqrt(np.mean(v**2)) / np.sqrt(np.mean(s.x_meas**2)):.2f}"
            for k, v in (("true a", s.a_true), ("paper", s.a_paper), ("paper-gyro", s.a_gyro))
        ),
        "2-8 s band power, max within [-1, +3] s of contact (m^2/s^4): "
        + ", ".join(f"{k} {np.nanmax(v[near]):.2g}" for k, v in bands.items()),
    ]
    return lines


def plot(s: ContactSeries, bands: dict[str, np.ndarray], path: Path) -> Path:
    """The two-panel figure (PNG, atomically)."""
    fig = Figure(figsize=(10.0, 6.5), layout="constrained")
    top, bottom = fig.subplots(2, 1, sharex=True)
    x = s.t - s.t_contact_s
    sel = (x >= WINDOW_S[0]) & (x <= WINDOW_S[1])
    top.plot(x[sel], s.x_meas[sel], color="0.6", lw=0.8, label="measured X'")
    top.plot(
        x[sel], s.a_paper[sel], color="tab:blue", lw=1.2, label="$a_x$ estimate: paper (X', Z')"
    )
    top.plot(x[sel], s.a_gyro[sel], color="tab:orange", lw=1.2, label="$a_x$ estimate: paper-gyro")
    top.plot(x[sel], s.a_true[sel], color="k", lw=1.0, label="true forward acceleration at the IMU")
    top.plot(
        x[sel],
        s.gravity[sel],
        color="tab:red",
        lw=1.2,
        ls="--",
        label=r"$-g\,\sin\theta$ (true pitch)",
    )
    top.set_ylabel("m/s$^2$")
    top.legend(fontsize="small", ncols=2, loc="upper left")
    top.set_title(
        "around the first contact with a 50 mm ridge (t = 0)", loc="left", fontsize="medium"
    )
    colours = {"true a": "k", "X'": "0.6", "paper": "tab:blue", "paper-gyro": "tab:orange"}
    for k, v in bands.items():
        bottom.plot(x[sel], v[sel], color=colours[k], lw=1.2, label=k)
    bottom.set_ylabel("2-8 s band power (m$^2$/s$^4$)")
    bottom.set_yscale("log")
    bottom.set_xlabel("time from contact (s)")
    bottom.legend(fontsize="small", ncols=4)
    for ax in (top, bottom):
        ax.axvline(0.0, color="tab:red", lw=0.8)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=90)
    return path


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=19_990)
    ap.add_argument("--height-mm", type=float, default=50.0)
    ap.add_argument("--profile", default="paddysim")
    ap.add_argument("--out", type=Path, default=FIGURE)
    args = ap.parse_args(argv)
    s = contact_series(args.seed, args.height_mm, args.profile)
    bands = band_power(s)
    print("\n".join(report(s, bands)))
    print(f"wrote {plot(s, bands, args.out)}")


if __name__ == "__main__":
    main()
