"""Identification of the robot model from no-obstacle recordings (the lost Table 2).

Method: the prediction-error method in its maximum-likelihood form (Ljung 1999,
ch. 7; Schweppe 1965): with the collision force frozen at zero (no obstacle: beta =
0, q_beta = 0), the EKF's innovations e_k with covariances S_k give the Gaussian
negative log-likelihood

    V(theta) = 1/2 sum_k [ log det S_k + e_k^T S_k^-1 e_k ]   (+ const),

minimised over the selected parameters with ``scipy.optimize.minimize`` (L-BFGS-B,
finite-difference gradient) in log space, so every parameter stays positive and
the steps are relative. Parameter sets whose filter diverges (non-finite
innovations) get an infinite cost. The first ``skip_s`` seconds of each trace are left out of
V (the filter's initial transient). Noise intensities may be fitted as well: they
set the likelihood's scale, so they are identifiable too.

Known motor command u_m is required (it drives the drive model, whose transients
carry the information on tau, b, c). Several traces (trials) can be combined; their
likelihoods add.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, fields, replace

import numpy as np
from scipy.optimize import minimize

from detector.estimation.ekf import estimate
from detector.estimation.model import IBETA, ModelParams, measurements_from_arrays
from detector.trace import ImuTrace

#: Parameters :func:`identify` can fit, with their search bounds (SI units, see
#: ModelParams): wide physical ranges, not sources.
BOUNDS: dict[str, tuple[float, float]] = {
    "tau": (0.02, 5.0),  # s
    "b": (1e-3, 10.0),  # m/s^2
    "c": (1e-2, 50.0),  # 1/s
    "alpha_z": (0.1, 100.0),  # 1/s
    "omega_p": (1.0, 30.0),  # rad/s
    "zeta_p": (5e-3, 2.0),  # 1
    "q_a": (1e-8, 10.0),  # m^2/s^5
    "q_z": (1e-8, 10.0),  # m^2/s^5
    "q_theta": (1e-8, 10.0),  # rad^2/s^3
    "r_accel": (1e-4, 1.0),  # m/s^2
    "r_gyro": (1e-5, 1.0),  # rad/s
}
DEFAULT_FIT = ("tau", "b", "c", "alpha_z", "omega_p", "zeta_p")
_FROZEN_BETA_VAR = 1e-12  # (1/s)^2, prior variance of beta = 0 during identification


@dataclass(frozen=True, kw_only=True)
class IdentificationResult:
    """Fitted model and fit report.

    Attributes:
        params: ``initial`` with the fitted fields replaced.
        fitted: names of the fitted fields.
        relative_std: approximate standard error of each fitted value divided by the
            value (from L-BFGS-B's inverse-Hessian estimate in log space; rough).
        initial_cost: V per sample at the initial parameters.
        final_cost: V per sample at the fitted parameters.
        nis_mean: mean NIS with the fitted parameters (close to m when consistent).
        n_samples: samples in V (after skipping each trace's start).
        n_evaluations: likelihood evaluations (EKF runs over all traces).
        success: the optimiser's convergence flag.
        message: the optimiser's message.
    """

    params: ModelParams
    fitted: tuple[str, ...]
    relative_std: dict[str, float]
    initial_cost: float
    final_cost: float
    nis_mean: float
    n_samples: int
    n_evaluations: int
    success: bool
    message: str


def _frozen_beta(params: ModelParams) -> ModelParams:
    p0 = list(params.p0_diag)
    p0[IBETA] = _FROZEN_BETA_VAR
    x0 = list(params.x0)
    x0[IBETA] = 0.0
    return replace(params, q_beta=0.0, x0=tuple(x0), p0_diag=tuple(p0), beta_nonnegative=False)  # type: ignore[arg-type]


def negative_log_likelihood(
    params: ModelParams,
    traces: Sequence[ImuTrace],
    *,
    use_gyro: bool = False,
    skip_s: float = 1.0,
) -> tuple[float, float, int]:
    """V (see module docstring) summed over traces, with beta frozen at 0.

    Returns:
        (V, mean NIS, number of samples in V).
    """
    p = _frozen_beta(params)
    total, nis_sum, count = 0.0, 0.0, 0
    for tr in traces:
        if tr.motor is None:
            raise ValueError(f"trace {tr.source or '?'} has no motor command u_m")
        y = measurements_from_arrays(tr.accel, tr.gyro, use_gyro=use_gyro)
        est = estimate(y, tr.motor, tr.dt, p, use_gyro=use_gyro)
        k0 = min(tr.n, max(0, round(skip_s / tr.dt)))
        sign, logdet = np.linalg.slogdet(est.S[k0:])
        if np.any(sign <= 0) or not np.all(np.isfinite(est.nis[k0:])):
            return math.inf, math.nan, 0
        total += 0.5 * float(np.sum(logdet + est.nis[k0:]))
        nis_sum += float(np.sum(est.nis[k0:]))
        count += tr.n - k0
    return total, nis_sum / max(count, 1), count


def identify(
    traces: ImuTrace | Sequence[ImuTrace],
    *,
    initial: ModelParams | None = None,
    fit: Sequence[str] = DEFAULT_FIT,
    use_gyro: bool = False,
    skip_s: float = 1.0,
    max_iter: int = 200,
) -> IdentificationResult:
    """Fit ModelParams fields to no-obstacle traces by maximum likelihood (PEM).

    Args:
        traces: one or more no-obstacle traces with known motor command.
        initial: starting point and values of the fields not fitted (default
            ``ModelParams()``).
        fit: names of the fields to fit (keys of :data:`BOUNDS`).
        use_gyro: include the gyro's pitch rate in the likelihood.
        skip_s: seconds at the start of each trace left out of the likelihood.
        max_iter: optimiser iteration limit.

    Raises:
        ValueError: an unknown field name, a trace without motor command, or a
            likelihood that cannot be evaluated at the initial parameters.
    """
    seq = [traces] if isinstance(traces, ImuTrace) else list(traces)
    if not seq:
        raise ValueError("identify needs at least one trace")
    for tr in seq:
        if tr.motor is None:
            raise ValueError(f"trace {tr.source or '?'} has no motor command u_m")
    names = tuple(fit)
    valid = {f.name for f in fields(ModelParams)}
    for name in names:
        if name not in BOUNDS or name not in valid:
            raise ValueError(f"cannot fit {name!r}; choose from {', '.join(BOUNDS)}")
    p_init = initial if initial is not None else ModelParams()

    def with_values(log_values: np.ndarray) -> ModelParams:
        values = {n: float(math.exp(v)) for n, v in zip(names, log_values, strict=True)}
        return replace(p_init, **values)

    evaluations = 0

    def cost(log_values: np.ndarray) -> float:
        nonlocal evaluations
        evaluations += 1
        try:
            with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
                value, _, n = negative_log_likelihood(
                    with_values(log_values), seq, use_gyro=use_gyro, skip_s=skip_s
                )
        except (ValueError, np.linalg.LinAlgError):
            return 1e300
        return value / max(n, 1) if math.isfinite(value) else 1e300

    x0 = np.array([math.log(getattr(p_init, n)) for n in names])
    bounds = [(math.log(BOUNDS[n][0]), math.log(BOUNDS[n][1])) for n in names]
    c0 = cost(x0)
    if not c0 < 1e300:
        raise ValueError("the likelihood cannot be evaluated at the initial parameters")
    res = minimize(cost, x0, method="L-BFGS-B", bounds=bounds, options={"maxiter": max_iter})
    fitted = with_values(res.x)
    _, nis_mean, count = negative_log_likelihood(fitted, seq, use_gyro=use_gyro, skip_s=skip_s)
    try:  # inverse Hessian of V/n in log space -> relative std of V's minimiser
        cov = np.asarray(res.hess_inv.todense()) / max(count, 1)
        rel = {n: float(math.sqrt(max(cov[i, i], 0.0))) for i, n in enumerate(names)}
    except AttributeError:
        rel = {n: math.nan for n in names}
    return IdentificationResult(
        params=fitted,
        fitted=names,
        relative_std=rel,
        initial_cost=c0,
        final_cost=float(res.fun),
        nis_mean=nis_mean,
        n_samples=count,
        n_evaluations=evaluations,
        success=bool(res.success),
        message=str(res.message),
    )
