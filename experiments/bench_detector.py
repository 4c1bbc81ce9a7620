"""Detector benchmark (run on demand: ``python3 experiments/bench_detector.py``).

Prints: CWT time for N = 400 and 2000 samples at 169 scales per mother wavelet beside
PyWavelets' ``pywt.cwt`` on the same scales; EKF throughput (batch) and the online
per-sample update time (median, p99); the full offline pipeline on an 18 s trace;
the online paper detector's per-sample cost; every online method's per-sample cost with the
shipped profile (``--online``: only that). Targets (issue 3): CWT <= 2 ms (N=400),
<= 8 ms (N=2000); EKF >= 20 000 samples/s; online p99 <= 1 ms; pipeline <= 20 ms.
"""

from __future__ import annotations

import sys
import time

import numpy as np
import pywt

from detector.estimation.ekf import EkfConfig, estimate, initial_state, step
from detector.estimation.model import ModelParams, measurements_from_arrays
from detector.estimation.synthetic import collision_trace
from detector.pipeline import detect
from detector.spectral.wavelets import WAVELET_NAMES, cwt, get_wavelet, scale_grid

DT = 0.05  # s
J = 168  # 169 scales (paper 4.1)
REPEATS = 30
PYWT_NAME = {"paul": "cmor1.5-1.0", "morlet": "cmor1.5-1.0", "mexhat": "mexh"}  # nearest


def _median_time(fn, repeats: int = REPEATS) -> float:
    fn()  # warm-up (caches, imports)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def bench_cwt(rng: np.random.Generator) -> None:
    print("CWT, 169 scales (s0 = 2 dt, dj = 1/24), median of", REPEATS)
    for n in (400, 2000):
        x = rng.standard_normal(n)
        for name in WAVELET_NAMES:
            mother = get_wavelet(name)
            ours = _median_time(lambda x=x, m=mother: cwt(x, DT, J=J, wavelet=m))
            scales = scale_grid(2.0 * DT, 1.0 / 24.0, J) / DT  # in samples for pywt
            pw_name = PYWT_NAME[name]
            theirs = _median_time(
                lambda x=x, s=scales, w=pw_name: pywt.cwt(x, s, w, method="fft"), repeats=5
            )
            print(
                f"  N={n:5d} {name:7s} ours {ours * 1e3:7.2f} ms   pywt.cwt({pw_name}, fft) "
                f"{theirs * 1e3:7.2f} ms   ratio ours/pywt {ours / theirs:5.2f}"
            )


def bench_ekf(rng: np.random.Generator) -> None:
    params = ModelParams()
    n = 20_000
    u = (np.arange(n) // 200 % 2).astype(float)
    y = np.column_stack([0.05 * rng.standard_normal(n), 9.8 + 0.05 * rng.standard_normal(n)])
    for use_gyro in (False, True):
        yy = np.column_stack([y, 0.01 * rng.standard_normal(n)]) if use_gyro else y
        t0 = time.perf_counter()
        estimate(yy, u, DT, params, use_gyro=use_gyro)
        rate = n / (time.perf_counter() - t0)
        config = EkfConfig(params=params, dt=DT, use_gyro=use_gyro)
        state = initial_state(config)
        per = np.empty(n)
        for k in range(n):
            t0 = time.perf_counter()
            state = step(state, yy[k], u[k])
            per[k] = time.perf_counter() - t0
        print(
            f"EKF (gyro={use_gyro!s:5s}): batch {rate:8.0f} samples/s; online step "
            f"median {np.median(per) * 1e6:6.1f} us, p99 {np.percentile(per, 99) * 1e6:6.1f} us"
        )


def bench_pipeline(rng: np.random.Generator) -> None:
    trace = collision_trace(rng, t_c=8.0, beta_step=5.0).trace
    for wavelet in WAVELET_NAMES:
        for use_gyro in (False, True):
            t = _median_time(
                lambda w=wavelet, g=use_gyro: detect(trace, wavelet=w, use_gyro=g), repeats=10
            )
            print(
                f"pipeline offline, paper, {wavelet:6s}, gyro={use_gyro!s:5s}, "
                f"18 s trace ({trace.n} samples): {t * 1e3:6.1f} ms"
            )
    from detector.decision.paper_rule import PaperDetector

    det = PaperDetector(use_gyro=True).online(trace.dt)
    per = np.empty(trace.n)
    for k in range(trace.n):
        t0 = time.perf_counter()
        det.push(float(trace.t[k]), trace.accel[k], trace.gyro[k], float(trace.motor[k]))
        per[k] = time.perf_counter() - t0
    print(
        f"online paper detector push (EKF + sliding-window CWT every sample): median "
        f"{np.median(per) * 1e3:.2f} ms, p99 {np.percentile(per, 99) * 1e3:.2f} ms"
    )
    y = measurements_from_arrays(trace.accel, trace.gyro)
    t = _median_time(lambda: estimate(y, trace.motor, trace.dt, ModelParams()), repeats=10)
    print(f"EKF alone on the 18 s trace: {t * 1e3:.1f} ms")


def bench_online_methods(rng: np.random.Generator) -> None:
    """Per-sample cost of every online method with the shipped profile (issue 8: the
    fast method's p99 must stay <= 1 ms), over five 18 s traces."""
    from detector.pipeline import METHODS, make_detector
    from detector.profiles import load_profile

    profile = load_profile("paddysim")
    traces = [collision_trace(rng, t_c=6.0, beta_step=10.0).trace for _ in range(5)]
    for method in METHODS:
        wall, cpu = [], []
        for trace in traces:
            det = make_detector(method, profile=profile).online(trace.dt)
            for k in range(trace.n):
                c0, t0 = time.thread_time(), time.perf_counter()
                det.push(float(trace.t[k]), trace.accel[k], trace.gyro[k], float(trace.motor[k]))
                wall.append(time.perf_counter() - t0)
                cpu.append(time.thread_time() - c0)
        a, c = np.array(wall) * 1e3, np.array(cpu) * 1e3
        print(
            f"online {method:16s} push ({a.size} samples): wall median {np.median(a):.3f} ms, "
            f"p99 {np.percentile(a, 99):.3f} ms; CPU (thread time, without preemption by "
            f"other jobs) median {np.median(c):.3f} ms, p99 {np.percentile(c, 99):.3f} ms "
            "(target p99 <= 1 ms)"
        )


def main() -> None:
    rng = np.random.default_rng(20261213)
    if "--online" in sys.argv[1:]:  # only the online methods' per-sample cost
        bench_online_methods(rng)
        return
    bench_cwt(rng)
    bench_ekf(rng)
    bench_pipeline(rng)
    bench_online_methods(rng)


if __name__ == "__main__":
    main()
