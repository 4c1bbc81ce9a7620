"""Issue 20's two levers on the paper's rule (detector.decision.paper_rule): the guard that
follows the cone of influence of the motor edges, and per-event thresholds.

Synthetic series at 20 Hz (the rule's inputs directly, no EKF): motor on 3-20 s of a
24 s trace; a_x steps by 0.3 m/s^2 at motor start (the resting pitch through gravity) and
rides up by 1 m/s^2 (a logistic step, 0.25 s time constant) ``t_c + 0.4`` s; beta's noise
drops from 1 to 0.2 at ``t_c`` (the collision's 0-1 s drop).  Noise from seeded generators.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from detector.decision import DecisionParams, edge_distance
from detector.decision.band_power import band_powers
from detector.decision.paper_rule import OnlineDetector, apply_rule, detect_offline
from detector.profiles import ProfileError, profile_from_dict
from detector.spectral.wavelets import get_wavelet

DT = 0.05  # s
T = np.arange(0.0, 24.0, DT)  # s
U = ((T >= 3.0) & (T < 20.0)).astype(float)
MOTOR_START_S = 3.0
HIT_S = (-0.25, 1.0)  # s, the project's hit window around contact

#: The shipped rule's thresholds and timing (steepest rise of the smoothed a_x).
BASE = DecisionParams(
    accel_peak_db=-12.0,
    beta_drop_db=2.0,
    guard_s=3.0,
    timing="steepest_rise",
    decel_lag_s=0.0,
    onset_search_s=(1.0, 1.0),
)
COI = replace(BASE, guard="coi", coi_margin=0.5)


def _series(seed: int, t_c: float | None) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    a_x = 0.3 * (T >= MOTOR_START_S) + 0.05 * rng.standard_normal(T.size)
    beta = rng.standard_normal(T.size)
    if t_c is not None:
        a_x = a_x + (T < 20.0) / (1.0 + np.exp(-(T - t_c - 0.4) / 0.25))
        beta = beta * np.where(T < t_c, 1.0, 0.2)
    return a_x, beta


def _hits(dets, t_c: float) -> int:
    return sum(HIT_S[0] <= d.t_collision_s - t_c <= HIT_S[1] for d in dets)


@pytest.mark.parametrize("seed", range(3))
def test_contact_1p5_s_after_motor_start_found_with_coi_guard_hidden_with_fixed(seed) -> None:
    t_c = MOTOR_START_S + 1.5
    a_x, beta = _series(seed, t_c)
    fixed, _ = detect_offline(T, U, a_x, beta, DT, decision=BASE)
    coi, _ = detect_offline(T, U, a_x, beta, DT, decision=COI)
    assert _hits(fixed, t_c) == 0  # the fixed 3 s guard hides it
    assert _hits(coi, t_c) == 1 and len(coi) == 1


@pytest.mark.parametrize("seed", range(3))
def test_coi_guard_raises_nothing_at_a_bare_motor_start(seed) -> None:
    a_x, beta = _series(seed, None)
    dets, powers = detect_offline(T, U, a_x, beta, DT, decision=COI)
    assert dets == ()
    assert powers.accel_usable is not None


def test_coi_power_equals_the_band_power_without_motor_edges() -> None:
    a_x, beta = _series(0, 9.0)
    plain = band_powers(a_x, beta, DT, decision=BASE)
    no_edges = band_powers(a_x, beta, DT, decision=COI, u=np.ones(T.size))
    assert no_edges.accel_rule_db is not None and plain.accel_rule_db is None
    np.testing.assert_allclose(no_edges.rule_db, plain.accel_db, rtol=0, atol=1e-9)
    assert no_edges.accel_usable is not None and no_edges.accel_usable.all()
    np.testing.assert_array_equal(no_edges.beta_db, plain.beta_db)
    # with edges the rule's power differs near them; the paper's band power is kept as is
    edged = band_powers(a_x, beta, DT, decision=COI, u=U)
    np.testing.assert_array_equal(edged.accel_db, plain.accel_db)
    near = edge_distance(U, DT) < 2.0
    assert np.max(np.abs(edged.rule_db[near] - plain.accel_db[near])) > 1.0
    np.testing.assert_allclose(
        edged.rule_db[~near & (edge_distance(U, DT) > 4.5)],
        plain.accel_db[~near & (edge_distance(U, DT) > 4.5)],
        atol=1e-9,
    )


@pytest.mark.parametrize("margin", [0.5, 1.0])
def test_usable_mask_follows_the_cone_of_the_shortest_band_period(margin) -> None:
    """Usable once the e-folding time of the band's smallest scale (Paul: s / sqrt 2,
    margin times) lies between the sample and the motor edge."""
    a_x, beta = _series(0, None)
    d = replace(COI, coi_margin=margin)
    powers = band_powers(a_x, beta, DT, decision=d, u=U)
    paul = get_wavelet("paul")
    s_min = d.accel_band[0] / paul.fourier_factor  # s, smallest scale of the band (about)
    reach = margin * paul.coi_factor * s_min  # s
    dist = edge_distance(U, DT)
    usable = powers.accel_usable
    assert usable is not None
    assert not usable[dist < reach - DT].any()
    assert usable[dist > reach + DT].all()


def test_edge_distance() -> None:
    dist = edge_distance(U, DT)
    assert dist[round(MOTOR_START_S / DT)] == 0.0
    assert dist[round(5.0 / DT)] == pytest.approx(2.0)
    assert np.isinf(edge_distance(np.ones(10), DT)).all()


def test_coi_guard_needs_the_motor_command() -> None:
    a_x, beta = _series(0, 9.0)
    with pytest.raises(ValueError, match="motor command"):
        band_powers(a_x, beta, DT, decision=COI)
    powers = band_powers(a_x, beta, DT, decision=BASE)
    with pytest.raises(ValueError, match="coi"):
        apply_rule(T, U, powers, COI)
    with pytest.raises(ValueError, match="guard"):
        DecisionParams(guard="cone")
    with pytest.raises(ValueError, match="coi_margin"):
        DecisionParams(coi_margin=0.0)


def test_thresholds_at_picks_the_edge_pair_inside_the_window_only() -> None:
    d = replace(BASE, edge_window_s=5.0, edge_peak_db=-6.0, edge_drop_db=9.0)
    assert d.thresholds_at(4.99) == (-6.0, 9.0)
    assert d.thresholds_at(5.0) == (-12.0, 2.0)
    assert d.thresholds_at(12.0) == (-12.0, 2.0)
    assert replace(d, edge_peak_db=None).thresholds_at(1.0) == (-12.0, 9.0)
    assert BASE.thresholds_at(0.5) == (-12.0, 2.0)  # no edge window: one pair


@pytest.mark.parametrize("seed", range(2))
def test_per_event_thresholds_apply_to_the_right_windows(seed) -> None:
    """A contact 6 s after motor start: an unreachable edge threshold silences it when the
    edge window (8 s) covers it and not when the window (5 s) ends before it; an
    unreachable free threshold silences it only outside the edge window."""
    t_c = MOTOR_START_S + 6.0
    a_x, beta = _series(seed, t_c)
    deaf = 100.0  # dB, a peak threshold nothing reaches
    assert _hits(detect_offline(T, U, a_x, beta, DT, decision=BASE)[0], t_c) == 1
    cases = {
        (8.0, deaf, -12.0): 0,  # in the edge window, deaf edge threshold
        (5.0, deaf, -12.0): 1,  # outside it: the free threshold decides
        (8.0, -12.0, deaf): 1,  # in the edge window: the free (deaf) one does not apply
        (5.0, -12.0, deaf): 0,  # outside it: deaf free threshold
    }
    for (window, edge_peak, free_peak), hits in cases.items():
        d = replace(BASE, edge_window_s=window, edge_peak_db=edge_peak, accel_peak_db=free_peak)
        dets, _ = detect_offline(T, U, a_x, beta, DT, decision=d)
        assert _hits(dets, t_c) == hits, (window, edge_peak, free_peak)
    # the edge window's beta drop threshold is its own, too
    d = replace(BASE, edge_window_s=8.0, edge_drop_db=60.0)
    assert _hits(detect_offline(T, U, a_x, beta, DT, decision=d)[0], t_c) == 0


class _Replay(OnlineDetector):
    """The online rule on given a_x and beta series (the EKF bypassed)."""

    def __init__(self, a_x, beta, decision) -> None:
        super().__init__(DT, decision=decision)
        self._series_k = 0
        self._a_x, self._b = a_x, beta

    def push(self, t, accel, gyro, u_m):  # type: ignore[override]
        k = self._series_k
        self._series_k += 1
        self._t.append(float(t))
        self._u.append(float(u_m))
        self._ax.append(float(self._a_x[k]))
        self._beta.append(float(self._b[k]))
        self._count += 1
        return self._evaluate()


def test_online_coi_guard_decides_the_early_contact_causally() -> None:
    t_c = MOTOR_START_S + 1.5
    a_x, beta = _series(0, t_c)
    for decision, expected in ((BASE, 0), (COI, 1)):
        det = _Replay(a_x, beta, decision)
        dets = [d for k in range(T.size) for d in det.push(T[k], None, None, U[k])]
        assert _hits(dets, t_c) == expected
        for d in dets:
            assert t_c < d.t_decision_s <= t_c + 1.5 + decision.online_delay_s + 1.0


def test_profile_reads_the_lever_fields() -> None:
    data = {
        "paper_filter": {
            "decision": {
                "paul": {
                    "guard": "coi",
                    "coi_margin": 0.5,
                    "edge_window_s": 5.0,
                    "edge_peak_db": -9.0,
                    "edge_drop_db": None,
                }
            }
        }
    }
    d = profile_from_dict(data).paper_filter.decision_for("paul")
    assert (d.guard, d.coi_margin, d.edge_window_s, d.edge_peak_db, d.edge_drop_db) == (
        "coi",
        0.5,
        5.0,
        -9.0,
        None,
    )
    data["paper_filter"]["decision"]["paul"]["guard"] = "cone"
    with pytest.raises(ProfileError, match="guard"):
        profile_from_dict(data)


def test_the_levers_test_block_is_the_registered_fresh_block() -> None:
    """experiments/tune_detector.py scores the levers on seed blocks ``levers_test_*``
    (the physics round's) only: inside the test range, disjoint from the round's training,
    validation and test sets and from the earlier test block."""
    from paddysim.seeds import seed_range
    from paddysim.studies.tuning import trials as script

    specs = script.lever_test_specs()
    for perturbed, name in ((False, "nominal"), (True, "perturbed")):
        block = seed_range(f"levers_test_{name}")
        seeds = {s.seed for s in specs if s.perturbed == perturbed}
        assert seeds in (set(), set(range(block.first, block.last + 1))), name
    others = {s.seed for specs_ in script.plan_sets(True).values() for s in specs_}
    assert not others & {s.seed for s in specs}
    assert sum(s.height_mm == 0 for s in specs if not s.perturbed) == 20
    # and the round's own test sets lie in its registered blocks, from their first seed
    for perturb in (True, False):
        for perturbed, name in ((False, "nominal"), (True, "perturbed")):
            block = seed_range(f"tuning_test_{name}")
            test = script.plan_sets(perturb)["test"]
            seeds = sorted(s.seed for s in test if s.perturbed == perturbed)
            if seeds:
                assert seeds == list(range(block.first, block.first + len(seeds))), name
                assert seeds[-1] <= block.last, name
