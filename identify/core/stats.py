"""Uncertainty and goodness of fit of a least-squares estimate.

- Covariance ``s^2 (J^T J)^-1`` over the estimated parameters, with ``s^2 = |r|^2 / (n - p)``,
  or, where residuals are correlated in time (a filtered speed, a drifting temperature),
  the Newey-West sandwich ``H^-1 Omega H^-1`` with Bartlett weights over L lags;
  95 % intervals from Student's t with n - p degrees of freedom.
- Parameters held fixed at values that carry their own uncertainty (c_v per current, from
  the valve fit) pass it on: the estimate moves with them as ``d theta = -H_ee^-1 H_ef d phi``,
  so ``Cov(theta) += S Cov(phi) S^T``.
- Identifiability: the singular values of the Jacobian with unit-norm columns. A ratio of
  smallest to largest below :data:`RANK_RATIO` is a rank-deficient Jacobian: the parameters
  on the weakest direction are not identifiable from the data, and get no standard error.
  Pairs with ``|rho| > 0.9`` are flagged.
- Statistics: RMSE, NRMSE (|r| / |y - mean y|, in %), MATLAB's fit percent (100 - NRMSE),
  R^2, and Gaussian AIC/BIC (``n ln(SSR/n) + 2k``, ``+ k ln n``); the residuals'
  autocorrelation with its 95 % band ``+-1.96/sqrt(n)`` (white residuals stay inside).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import special as _special

from isu_bench.identify.core.numbers import rounded

RANK_RATIO = 1e-7
CORRELATION_FLAG = 0.9


@dataclass(frozen=True)
class Uncertainty:
    """Covariance of the estimate and what the Jacobian says about identifiability.

    Attributes
    ----------
    covariance : numpy.ndarray
        n x n over all parameters; NaN where a parameter has no uncertainty (fixed without
        one, at a bound, not identifiable); fixed parameters with a given covariance keep it.
    sigma2 : float
        Residual variance s^2.
    dof : int
        n_observations - n_estimated.
    t95 : float
        Student-t quantile for 95 % intervals.
    singular_ratio : float
        Smallest over largest singular value of the column-normalised Jacobian.
    unidentifiable : tuple of int
        Parameters on directions below :data:`RANK_RATIO`.
    iid_stderr : numpy.ndarray
        Standard errors as if the residuals were white (``s^2 H^-1``), for comparison.
    method : str
        ``"iid"`` or ``"newey-west"``.
    """

    covariance: np.ndarray
    sigma2: float
    dof: int
    t95: float
    singular_ratio: float
    singular_values: np.ndarray
    unidentifiable: tuple
    iid_stderr: np.ndarray
    method: str

    @property
    def stderr(self) -> np.ndarray:
        return np.sqrt(np.diag(self.covariance))

    def correlation(self) -> np.ndarray:
        s = self.stderr
        with np.errstate(invalid="ignore", divide="ignore"):
            rho = self.covariance / np.outer(s, s)
        return rho


def long_run_scores(pieces, n_parameters: int, lags) -> np.ndarray:
    """Newey-West "meat" of the scores s_t = J_t^T r_t, exactly: ``sum_{|l| <= L} (1 - |l|/(L+1)) Gamma_l``.

    ``Gamma_l = sum_t s_t s_{t-l}^T`` over each segment (no lag crosses a segment), so that
    with ``L = 0`` this is ``J^T diag(r^2) J``. ``pieces`` are (residuals, local Jacobian,
    local-to-global index) per segment; ``lags`` is one L for all segments or one per
    segment (runs whose residuals are correlated over different lengths, e.g. a speed filter
    of 5 % of each run's period).

    The Bartlett weight of lag l is the number of windows of L+1 consecutive samples that hold
    both samples, over L+1, when the windows run past both ends of the segment (the scores
    taken as zero there). So the sum is ``(1/(L+1)) sum_m B_m B_m^T`` over every window m,
    B_m the sum of the scores in it, which cumulative sums give in one pass: O(n k^2) however
    long the lags (a 0.02 Hz stiffness run filters over thousands of samples).
    """
    omega = np.zeros((n_parameters, n_parameters))
    pieces = list(pieces)
    per_piece = np.broadcast_to(np.asarray(lags, dtype=int), (len(pieces),))
    for (r, J, index), lag in zip(pieces, per_piece):
        S = J * r[:, None]
        n = S.shape[0]
        L = int(min(max(int(lag), 0), max(n - 1, 0)))
        C = np.vstack([np.zeros((1, S.shape[1])), np.cumsum(S, axis=0)])
        starts = np.arange(-L, n)  # window m holds samples m .. m + L, cut to the segment
        B = C[np.minimum(starts + L, n - 1) + 1] - C[np.maximum(starts, 0)]
        local = B.T @ B / (L + 1)
        idx = np.asarray(index)
        np.add.at(omega, (idx[:, None], idx[None, :]), local)
    return omega


def uncertainty(H, cost, n_observations, estimated, *, fixed_covariance=None, meat=None) -> Uncertainty:
    """Covariance at a least-squares solution from its normal equations.

    Parameters
    ----------
    H : numpy.ndarray
        J^T J over all parameters.
    cost : float
        1/2 |r|^2.
    n_observations : int
    estimated : array_like of bool
        Parameters the fit estimated (varying and not at a bound).
    fixed_covariance : numpy.ndarray, optional
        n x n covariance of the fixed parameters (rows/columns of estimated ones ignored).
    meat : numpy.ndarray, optional
        Long-run covariance of the scores (:func:`long_run_scores`): the sandwich
        ``H^-1 meat H^-1 n/(n-k)`` replaces ``s^2 H^-1``, for residuals correlated in time.
    """
    H = np.asarray(H, dtype=float)
    n = H.shape[0]
    e = np.asarray(estimated, dtype=bool)
    k = int(e.sum())
    dof = max(int(n_observations) - k, 1)
    sigma2 = 2.0 * cost / dof
    cov = np.full((n, n), np.nan)
    ratio, svals, weak = 1.0, np.array([]), ()
    if k:
        He = H[np.ix_(e, e)]
        norm = 1.0 / np.sqrt(np.maximum(np.diag(He), 1e-300))
        Hn = He * norm[:, None] * norm[None, :]
        w, V = np.linalg.eigh(Hn)
        w = np.maximum(w, 0.0)
        svals = np.sqrt(w[::-1])
        ratio = float(svals[-1] / svals[0]) if svals[0] > 0 else 0.0
        keep = np.sqrt(w) > RANK_RATIO * svals[0]
        inv = (V[:, keep] / w[keep]) @ V[:, keep].T
        cov_e = sigma2 * inv * norm[:, None] * norm[None, :]
        iid = np.sqrt(np.maximum(np.diag(cov_e), 0.0))
        if meat is not None:
            Hinv = inv * norm[:, None] * norm[None, :]
            cov_e = Hinv @ np.asarray(meat)[np.ix_(e, e)] @ Hinv * (n_observations / dof)
        idx = np.flatnonzero(e)
        weak_local = set()
        for j in np.flatnonzero(~keep):
            weak_local.update(np.flatnonzero(np.abs(V[:, j]) > 0.1).tolist())
        weak = tuple(int(idx[i]) for i in sorted(weak_local))
        if fixed_covariance is not None:
            f = ~e & np.isfinite(np.diag(fixed_covariance))
            if f.any():
                Cf = np.asarray(fixed_covariance)[np.ix_(f, f)]
                S = -(inv * norm[:, None] * norm[None, :]) @ H[np.ix_(e, f)]
                cov_e = cov_e + S @ Cf @ S.T
                cov[np.ix_(e, f)] = S @ Cf
                cov[np.ix_(f, e)] = (S @ Cf).T
                cov[np.ix_(f, f)] = Cf
        cov[np.ix_(e, e)] = cov_e
        for i in weak:
            cov[i, :] = np.nan
            cov[:, i] = np.nan
    elif fixed_covariance is not None:
        f = np.isfinite(np.diag(fixed_covariance))
        cov[np.ix_(f, f)] = np.asarray(fixed_covariance)[np.ix_(f, f)]
    iid_full = np.full(n, np.nan)
    if k:
        iid_full[e] = iid
    return Uncertainty(
        covariance=cov, sigma2=float(sigma2), dof=dof, t95=float(_special.stdtrit(dof, 0.975)), singular_ratio=ratio,
        singular_values=svals, unidentifiable=weak, iid_stderr=iid_full,
        method="iid" if meat is None else "newey-west",
    )


def flagged_correlations(rho: np.ndarray, names, *, limit=CORRELATION_FLAG) -> list[dict]:
    """Pairs with |rho| above the limit, largest first."""
    out = []
    n = len(names)
    for i in range(n):
        for j in range(i + 1, n):
            if np.isfinite(rho[i, j]) and abs(rho[i, j]) > limit:
                out.append({"a": names[i], "b": names[j], "rho": float(rho[i, j])})
    return sorted(out, key=lambda d: -abs(d["rho"]))


def fit_statistics(y, residual, n_parameters: int) -> dict:
    """RMSE, NRMSE %, fit %, R^2, AIC, BIC of residuals r = y - y_model (y's unit)."""
    y = np.asarray(y, dtype=float)
    r = np.asarray(residual, dtype=float)
    n = r.size
    ssr = float(r @ r)
    sst = float(np.sum((y - y.mean()) ** 2)) if n else 0.0
    nrmse = float(np.sqrt(ssr / sst)) if sst > 0 else float("nan")
    loglik_term = n * np.log(ssr / n) if ssr > 0 else float("-inf")
    return {
        "observations": int(n),
        "parameters": int(n_parameters),
        "rmse": float(np.sqrt(ssr / n)) if n else float("nan"),
        "nrmse_pct": 100.0 * nrmse,
        "fit_pct": 100.0 * (1.0 - nrmse),
        "r2": 1.0 - ssr / sst if sst > 0 else float("nan"),
        "aic": float(loglik_term + 2 * n_parameters),
        "bic": float(loglik_term + n_parameters * np.log(n)) if n else float("nan"),
    }


def rounded_statistics(y, residual, n_parameters: int, *, scale: float = 1e3, unit: str = "kN") -> dict:
    """:func:`fit_statistics` of ``y / scale`` (6 significant digits; AIC and BIC to 12, compared by differences)."""
    s = fit_statistics(np.asarray(y) / scale, np.asarray(residual) / scale, n_parameters)
    digits = {"aic": 12, "bic": 12}
    return {key: (rounded(v, digits.get(key, 6)) if isinstance(v, float) else v) for key, v in s.items()} | {"unit": unit}


def adequacy(y, residual, compression, segments) -> dict:
    """How well a fit describes its data, beyond R^2: the numbers the fit's adequacy gates read.

    - ``r2``, ``nrmse_pct``: of the whole signal (:func:`fit_statistics`);
    - ``residual_asymmetry_pct``: the mean residual in compression minus that in rebound, in % of
      the signal's RMS: a model that describes one direction worse than the other leaves it;
    - ``rms_residual_compression``, ``rms_residual_rebound``: in the signal's unit;
    - ``lag1_autocorrelation``: of the residuals, pooled over the segments (no lag crosses one):
      near 0 for white residuals, near 1 where the model misses a shape the data follow.
    """
    y = np.asarray(y, dtype=float)
    r = np.asarray(residual, dtype=float)
    up = np.asarray(compression, dtype=bool)
    s = fit_statistics(y, r, 0)
    rms = float(np.sqrt(np.mean(y * y))) or 1.0
    mean_c = float(np.mean(r[up])) if up.any() else 0.0
    mean_r = float(np.mean(r[~up])) if (~up).any() else 0.0
    acf = autocorrelation(segments, 1)["acf"]
    return {
        "r2": rounded(s["r2"], 8), "nrmse_pct": rounded(s["nrmse_pct"]),
        "residual_asymmetry_pct": rounded(100 * (mean_c - mean_r) / rms),
        "rms_residual_compression": rounded(np.sqrt(np.mean(r[up] ** 2)) if up.any() else None),
        "rms_residual_rebound": rounded(np.sqrt(np.mean(r[~up] ** 2)) if (~up).any() else None),
        "lag1_autocorrelation": rounded(acf[1] if len(acf) > 1 else None),
    }


def autocorrelation(segments, max_lag: int = 50) -> dict:
    """Residual autocorrelation over lags 0..max_lag, pooled over segments (no lag crosses one).

    The segments, each less its mean, are laid end to end with ``max_lag`` zeros between them, so
    that a product at any lag up to ``max_lag`` pairs samples of one segment only: one dot product
    per lag over the whole signal, however many segments there are.
    """
    centred = [np.asarray(r, dtype=float) for r in segments]
    centred = [r - r.mean() for r in centred if r.size]
    n = sum(r.size for r in centred)
    gap = np.zeros(max_lag)
    joined = np.concatenate([piece for r in centred for piece in (r, gap)]) if centred else np.zeros(0)
    den = float(joined @ joined)
    longest = max((r.size for r in centred), default=0)
    num = np.zeros(max_lag + 1)
    for k in range(min(max_lag, longest - 1) + 1):
        num[k] = float(joined[: joined.size - k] @ joined[k:])
    acf = num / den if den > 0 else num
    return {"lags": list(range(max_lag + 1)), "acf": acf.tolist(), "band95": 1.96 / np.sqrt(max(n, 1))}
