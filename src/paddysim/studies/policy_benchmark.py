"""The learned-policy benchmark: every policy on the same held-out episodes, reported the
way RL results are trusted (Agarwal et al., "Deep RL at the edge of the statistical
precipice", NeurIPS 2021, with their ``rliable`` library, the ``rl`` extra).

* Scores: one return per (training run, episode); a scripted policy is one "run".
* Aggregates: the mean and the interquartile mean (IQM) over runs x episodes, with 95 %
  stratified-bootstrap intervals (runs resampled within each episode, and the episodes
  resampled too: ``task_bootstrap``, so the interval covers a new draw of episodes).
* Comparisons, paired per episode: learnt - forward, the share of the forward -> oracle
  gap closed, and the probability of improvement over the hand-written back-off
  (P(X > Y) over run pairs, averaged over episodes).
* The oracle: per episode the better of full forward and always-avoid (hindsight).
* How many training runs: from a pilot's spread (the between-run standard deviation of
  the mean validation return), the runs a 95 % interval of half-width ``half_width``
  needs (:func:`runs_needed`).

Bands of ridge height: 0-45, 45-55, 55-70 mm (below, at and above the stranding edge).
"""

from __future__ import annotations

import contextlib
import math
import warnings
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from paddysim.envs.policy_runs import Episode

#: Height bands, mm (low inclusive, high exclusive; the last includes 70).
BANDS_MM: tuple[tuple[float, float], ...] = ((0.0, 45.0), (45.0, 55.0), (55.0, 70.0001))
#: Bootstrap resamples of every interval [rliable's recommendation is >= 2 000].
REPS = 2000


@dataclass(frozen=True)
class Scores:
    """Returns of one policy: ``returns[run, episode]`` and the episodes' heights (mm)."""

    name: str
    returns: np.ndarray  # (runs, episodes)
    heights_mm: np.ndarray  # (episodes,)
    ends: tuple[tuple[str, ...], ...]  # per run, per episode


def scores_of(name: str, runs: Sequence[Sequence[Episode]]) -> Scores:
    """:class:`Scores` of one policy's runs (each a list of episodes on the same seeds);
    ValueError when the runs met different episodes."""
    seeds = [tuple(e.seed for e in run) for run in runs]
    if len(set(seeds)) != 1:
        raise ValueError(f"{name}: the runs were evaluated on different episodes")
    return Scores(
        name=name,
        returns=np.array([[e.ret for e in run] for run in runs], dtype=np.float64),
        heights_mm=np.array([e.ridge_height_m * 1000.0 for e in runs[0]]),
        ends=tuple(tuple(e.end_reason for e in run) for run in runs),
    )


def oracle(forward: Scores, avoid: Scores) -> Scores:
    """Per episode the better of full forward and always-avoid."""
    best = np.maximum(forward.returns[0], avoid.returns[0])[None, :]
    ends = tuple(
        f if fr >= ar else a
        for f, a, fr, ar in zip(
            forward.ends[0], avoid.ends[0], forward.returns[0], avoid.returns[0], strict=True
        )
    )
    return Scores("oracle", best, forward.heights_mm, (ends,))


@contextlib.contextmanager
def _seeded(rng: np.random.Generator) -> Iterator[np.random.RandomState]:
    """rliable with reproducible draws from ``rng``: it takes a legacy RandomState (passed
    on to arch, whose FutureWarning about it is hidden), but its stratified resampling
    draws from numpy's *global* state (``np.random.choice``), so that is seeded from
    ``rng`` here and restored afterwards."""
    saved = np.random.get_state()  # noqa: NPY002 (rliable draws from the global state)
    np.random.seed(int(rng.integers(0, 2**32 - 1)))  # noqa: NPY002 (as above)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", FutureWarning)
            yield np.random.RandomState(int(rng.integers(0, 2**32 - 1)))
    finally:
        np.random.set_state(saved)  # noqa: NPY002 (as above)


def probability_of_improvement(x: np.ndarray, y: np.ndarray) -> float:
    """P(X > Y) of ``x`` (runs_x, episodes) over ``y`` (runs_y, episodes): per episode the
    share of run pairs where X wins (ties count one half), averaged over the episodes.
    The definition of ``rliable.metrics.probability_of_improvement`` (its Mann-Whitney U
    over the run pairs), vectorised: the bootstrap calls it thousands of times."""
    dx = x[:, None, :] - y[None, :, :]  # (runs_x, runs_y, episodes)
    wins = (dx > 0).sum(axis=(0, 1)) + 0.5 * (dx == 0).sum(axis=(0, 1))
    return float(np.mean(wins / (x.shape[0] * y.shape[0])))


def aggregate(scores: Scores, rng: np.random.Generator, *, reps: int = REPS) -> dict[str, Any]:
    """Mean and IQM with 95 % stratified-bootstrap intervals (runs and episodes; ``reps``
    bootstrap samples)."""
    from rliable import library as rly
    from rliable import metrics

    def both(x: np.ndarray) -> np.ndarray:
        return np.array([metrics.aggregate_mean(x), metrics.aggregate_iqm(x)])

    with _seeded(rng) as state:
        point, interval = rly.get_interval_estimates(
            {scores.name: scores.returns},
            both,
            task_bootstrap=True,
            reps=reps,
            random_state=state,
        )
    p, ci = point[scores.name], interval[scores.name]
    return {
        "runs": int(scores.returns.shape[0]),
        "episodes": int(scores.returns.shape[1]),
        "mean": float(p[0]),
        "mean_ci": [float(ci[0, 0]), float(ci[1, 0])],
        "iqm": float(p[1]),
        "iqm_ci": [float(ci[0, 1]), float(ci[1, 1])],
        "run_means": [float(m) for m in scores.returns.mean(axis=1)],
    }


def _paired(learnt: Scores, *others: Scores) -> np.ndarray:
    """(runs, episodes, 1 + len(others)): the learnt runs and, broadcast over runs, the
    others' returns on the same episodes (so a bootstrap keeps episodes paired)."""
    runs = learnt.returns.shape[0]
    cols = [learnt.returns] + [np.repeat(o.returns[:1], runs, axis=0) for o in others]
    return np.stack(cols, axis=-1)


def compare(
    learnt: Scores,
    forward: Scores,
    best: Scores,
    backoff: Scores,
    rng: np.random.Generator,
    *,
    reps: int = REPS,
) -> dict[str, Any]:
    """Paired comparisons of the learnt runs with forward, the oracle and the back-off:
    mean difference to forward, share of the gap closed, P(learnt > back-off) (``reps``
    bootstrap samples each)."""
    from rliable import library as rly

    stacked = _paired(learnt, forward, best)

    def diff_and_gap(a: np.ndarray) -> np.ndarray:
        d = float(np.mean(a[..., 0] - a[..., 1]))
        gap = float(np.mean(a[..., 2] - a[..., 1]))
        return np.array([d, d / gap if gap > 0 else np.nan])

    with _seeded(rng) as state:
        point, interval = rly.get_interval_estimates(
            {"paired": stacked},
            diff_and_gap,
            task_bootstrap=True,
            reps=reps,
            random_state=state,
        )
    with _seeded(rng) as state:
        poi_point, poi_ci = rly.get_interval_estimates(
            {"poi": [learnt.returns, backoff.returns]},
            probability_of_improvement,
            reps=reps,
            random_state=state,
        )
    p, ci = point["paired"], interval["paired"]
    return {
        "minus_forward": float(p[0]),
        "minus_forward_ci": [float(ci[0, 0]), float(ci[1, 0])],
        "gap_closed": float(p[1]),
        "gap_closed_ci": [float(ci[0, 1]), float(ci[1, 1])],
        "p_improve_over_backoff": float(poi_point["poi"]),
        "p_improve_over_backoff_ci": [float(v) for v in np.ravel(poi_ci["poi"])],
    }


def band_means(scores: Scores) -> list[dict[str, Any]]:
    """Mean return per height band with a 95 % Student-t interval over the band's
    episodes (each episode's mean over the runs)."""
    from detector.stats import t_interval

    per_episode = scores.returns.mean(axis=0)
    out = []
    for lo, hi in BANDS_MM:
        x = per_episode[(scores.heights_mm >= lo) & (scores.heights_mm < hi)]
        if len(x) == 0:
            out.append({"n": 0, "mean": None, "ci": [None, None]})
            continue
        m, ci_lo, ci_hi = t_interval(x)
        out.append({"n": len(x), "mean": m, "ci": [ci_lo, ci_hi]})
    return out


def runs_needed(run_means: Sequence[float], half_width: float, minimum: int = 3) -> int:
    """Training runs whose mean return has a 95 % interval of +- ``half_width`` given
    the pilot's between-run spread (normal approximation, at least ``minimum``)."""
    x = np.asarray(run_means, dtype=np.float64)
    if len(x) < 2:
        return minimum
    sd = float(np.std(x, ddof=1))
    return max(minimum, math.ceil((1.96 * sd / half_width) ** 2))


def _fmt(x: float | None, digits: int = 1) -> str:
    return "-" if x is None or not math.isfinite(x) else f"{x:.{digits}f}"


def _ci(pair: Sequence[float | None], digits: int = 1) -> str:
    lo, hi = pair
    return "-" if lo is None or hi is None else f"[{_fmt(lo, digits)}, {_fmt(hi, digits)}]"


def summary_table(results: dict[str, Any]) -> str:
    """The overall table (Markdown): per policy mean and IQM with intervals, the ends."""
    from paddysim.markdown import md_table

    rows = []
    for name, r in results["policies"].items():
        a = r["aggregate"]
        runs = f"{a['runs']} (run means {', '.join(_fmt(m) for m in a['run_means'])})"
        ends = ", ".join(f"{k} {v}" for k, v in sorted(r["ends"].items()))
        rows.append(
            [
                name,
                runs if a["runs"] > 1 else "1",
                f"{_fmt(a['mean'])} {_ci(a['mean_ci'])}",
                f"{_fmt(a['iqm'])} {_ci(a['iqm_ci'])}",
                ends,
            ]
        )
    head = ["policy", "runs", "mean return [95 % CI]", "IQM [95 % CI]", "episode ends"]
    return md_table(head, rows)


def comparison_table(results: dict[str, Any]) -> str:
    """Paired comparisons of each learnt policy (Markdown)."""
    from paddysim.markdown import md_table

    rows = []
    for name, c in results["comparisons"].items():
        rows.append(
            [
                name,
                f"{_fmt(c['minus_forward'])} {_ci(c['minus_forward_ci'])}",
                f"{_fmt(c['gap_closed'], 2)} {_ci(c['gap_closed_ci'], 2)}",
                f"{_fmt(c['p_improve_over_backoff'], 2)} {_ci(c['p_improve_over_backoff_ci'], 2)}",
            ]
        )
    head = [
        "learnt policy",
        "minus forward [95 % CI]",
        "share of the forward -> oracle gap closed",
        "P(improves on backoff)",
    ]
    return md_table(head, rows)


def band_table(results: dict[str, Any]) -> str:
    """Mean return per height band with intervals (Markdown)."""
    from paddysim.markdown import md_table

    names = list(results["policies"])
    bands = [f"{lo:g}-{min(hi, 70.0):.0f} mm" for lo, hi in BANDS_MM]
    first = results["policies"][names[0]]["bands"]
    rows = [["episodes", *[str(b["n"]) for b in first]]]
    for name in names:
        cells = [f"{_fmt(b['mean'])} {_ci(b['ci'])}" for b in results["policies"][name]["bands"]]
        rows.append([name, *cells])
    return md_table(["policy", *bands], rows)


def plot_curves(
    path: Any, curves: dict[str, list[tuple[int, float, str]]], lines: dict[str, float]
) -> None:
    """Learning curves (training return, moving mean over 100 episodes, against env
    steps) of each run, with horizontal ``lines`` (name -> held-out mean return)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from detector.fileio import atomic_path

    fig, ax = plt.subplots(figsize=(7.0, 4.0))
    for name, episodes in curves.items():
        if not episodes:
            continue
        steps = np.array([s for s, _, _ in episodes], dtype=float)
        ret = np.array([r for _, r, _ in episodes], dtype=float)
        k = min(100, len(ret))
        smooth = np.convolve(ret, np.ones(k) / k, mode="valid")
        ax.plot(steps[k - 1 :] / 1000.0, smooth, lw=1.2, label=f"{name} (training episodes)")
    styles = iter(["--", ":", "-."])
    for name, value in lines.items():
        ax.axhline(value, color="k", ls=next(styles, "--"), lw=1.0, label=f"{name} (held out)")
    ax.set_xlabel("env steps (thousands; 0.05 s each)")
    ax.set_ylabel("return per episode (moving mean of 100)")
    ax.set_title("PPO on paddysim/RidgeDecision-v0")
    ax.legend(fontsize=7, loc="lower right")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=120, format="png")
    plt.close(fig)
