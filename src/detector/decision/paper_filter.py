"""The paper's own filter configuration: two accelerometers (X', Z'), no gyro.

The paper's estimator measures only the X' and Z' specific forces (its section 3.2) and
compares the measured X' with the estimated forward acceleration ``a_x`` in its Fig. 7(a):
its ``a_x`` estimate follows X'.  That is what its collision rule needs in this simulator:
the 2-8 s peak at contact is the robot's ride-up pitch seen through gravity in X'
(``-g sin(theta)``, docs/detector.md "What the paper's rule detects"), so the filter must
leave gravity in ``a_x``.  A filter that removes gravity from ``a_x`` (the gyro-aided one,
method ``paper-gyro``) leaves the rule nothing to find.

This module holds the configuration (:class:`PaperFilter`: the model, the rule per mother
wavelet and the provenance) and the published criterion it is chosen by
(:func:`follow_ratio`, :data:`FOLLOW_CRITERION`).  The state and observation equations
are those of :mod:`detector.estimation.model` with ``use_gyro = False``.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from detector.decision import DecisionParams
from detector.estimation.model import ModelParams
from detector.spectral.wavelets import WAVELET_NAMES


@dataclass(frozen=True, kw_only=True)
class FollowCriterion:
    """The paper's Fig. 7(a) criterion in numbers: the ``a_x`` estimate follows X'.

    A filter configuration passes on a no-obstacle trial when
    ``RMS(a_x_hat - X') / RMS(X') <= max_ratio`` (both in m/s^2, over the whole trial).
    The paper shows the two curves on top of each other and gives no number; 0.10 means
    the estimate keeps 99 % of X''s power (1 - 0.10^2).  Source: design choice stated in
    docs/detector.md ("The paper's filter"), measured values in the profile's provenance.
    """

    max_ratio: float = 0.10  # 1, largest RMS(a_x_hat - X') / RMS(X') on a 0 mm trial


FOLLOW_CRITERION = FollowCriterion()

#: The two-accelerometer model for simulated trials, used by profile files that have no
#: ``paper_filter`` section (written before it existed): the paper's drive and pitch
#: placeholders (:class:`detector.estimation.model.ModelParams`: about 0.1 m/s at u_m = 1, pitching
#: at 1.33 Hz) with a stiff pitch (small q_theta: the pitch stays near level, so X' is explained by
#: a_x) and a large a_x process noise (q_a: a_x follows X').  Chosen by
#: ``paddysim.studies.tuning.noise.choose_paper_noise`` on the no-obstacle training trials
#: (seeds 13000-13009 nominal and 18000-18009 perturbed, drawn run-ups): the smoothest
#: candidate of its grid whose worst trial meets :data:`FOLLOW_CRITERION` (follow ratio
#: worst 0.065, median 0.032 over the 20 trials).
SIMULATED_PAPER_FILTER_MODEL = ModelParams(
    q_a=1.0,  # m^2/s^5, intensity on da_x/dt; chosen by the criterion (training, 0 mm)
    q_theta=1e-4,  # rad^2/s^3, intensity on d(omega)/dt: stiff pitch; chosen with q_a
)


def _default_decisions() -> dict[str, DecisionParams]:
    return {w: DecisionParams.for_wavelet(w) for w in WAVELET_NAMES}


@dataclass(frozen=True, kw_only=True)
class PaperFilter:
    """The filter and rule of method ``paper``: X' and Z' only (``use_gyro`` is False).

    The defaults are the code defaults (the "synthetic" profile: the filter's own model,
    tuned on ``src/detector/estimation/synthetic.py`` traces); :func:`legacy_paper_filter`
    is what a profile file without the section gets.

    Attributes:
        model: the estimator's robot model (:class:`detector.estimation.model.ModelParams`).
        decision: the paper's rule per mother wavelet ("paul", "morlet", "mexhat").
        provenance: how the values were chosen (free-form, JSON).
    """

    model: ModelParams = field(default_factory=ModelParams)
    decision: dict[str, DecisionParams] = field(default_factory=_default_decisions)
    provenance: dict[str, Any] = field(default_factory=dict)

    def decision_for(self, wavelet: str) -> DecisionParams:
        """The rule's parameters for ``wavelet`` (the wavelet defaults when not tuned)."""
        return self.decision.get(wavelet, DecisionParams.for_wavelet(wavelet))

    def with_decision(self, wavelet: str, decision: DecisionParams) -> PaperFilter:
        """A copy with the rule for ``wavelet`` replaced."""
        return replace(self, decision={**self.decision, wavelet: decision})


def legacy_paper_filter() -> PaperFilter:
    """The section a profile file without ``paper_filter`` gets: the simulator's
    development choice :data:`SIMULATED_PAPER_FILTER_MODEL` with the rule's wavelet
    defaults (re-tuned by ``experiments/tune_detector.py``)."""
    return PaperFilter(
        model=SIMULATED_PAPER_FILTER_MODEL,
        provenance={
            "source": "detector.decision.paper_filter.SIMULATED_PAPER_FILTER_MODEL (the profile "
            "file has no paper_filter section); rule: DecisionParams.for_wavelet defaults"
        },
    )


def follow_ratio(a_x_hat: ArrayLike, x_meas: ArrayLike) -> float:
    """``RMS(a_x_hat - X') / RMS(X')`` (1) of one trial: how closely the ``a_x`` estimate
    follows the measured X' specific force (both m/s^2, same samples, shape (N,)).

    Raises:
        ValueError: shapes differ, or X' is identically zero.
    """
    est = np.asarray(a_x_hat, dtype=float)
    meas = np.asarray(x_meas, dtype=float)
    if est.shape != meas.shape or est.ndim != 1:
        raise ValueError(f"a_x_hat {est.shape} and X' {meas.shape} must be equal 1-D shapes")
    rms_meas = float(np.sqrt(np.mean(meas**2)))
    if not rms_meas > 0.0:
        raise ValueError("X' is identically zero: the follow ratio is undefined")
    return float(np.sqrt(np.mean((est - meas) ** 2))) / rms_meas
