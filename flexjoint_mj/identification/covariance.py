"""Covariance of least-squares estimates whose residuals are correlated in time.

At the optimum of ``½ Σ r²`` the estimate moves with the residuals as
``δ ≈ -(JᵀJ)⁻¹ Jᵀ r``, so its covariance is ``(JᵀJ)⁻¹ S (JᵀJ)⁻¹`` with ``S`` the
covariance of the score ``Jᵀ r = Σ_t g_t``, ``g_t`` the contribution of sample time
``t`` (all channels of that sample together, so that correlation between channels
counts too). White residuals give ``S = σ² JᵀJ``, the textbook formula. Encoder
rounding while a shaft rests, the speed filter of a loop, and a model that is not
quite the arm make the residuals coloured, and then the textbook formula is too
narrow. Here ``S`` is estimated by batch means (the sum of ``g_t`` over blocks long
enough to be nearly independent; Flegal & Jones 2010 for the estimator, Newey & West
1987 for the sandwich): the block length is several times the lag at which the
scores' autocorrelation has decayed, and the intervals use Student's t with as many
degrees of freedom as blocks, less one.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy import stats

__all__ = ["Covariance", "sandwich_covariance", "decorrelation_lag"]

_DECAYED = 0.05  # autocorrelation below which two scores count as unrelated
_BLOCK_FACTOR = 4  # blocks this many times the decorrelation lag
_MIN_BLOCK = 20  # samples


@dataclasses.dataclass(frozen=True)
class Covariance:
    """The covariance of an estimate and what it rests on.

    Attributes
    ----------
    matrix : ndarray, shape (n, n)
        Covariance of the scaled unknowns.
    white : ndarray, shape (n, n)
        The textbook ``s² (JᵀJ)⁻¹`` beside it.
    block_samples : int
        Block length of the batch means, samples.
    blocks : int
        Number of blocks.
    t_quantile : float
        Student's t quantile of a two-sided 95 % interval with ``blocks - 1`` degrees
        of freedom.
    """

    matrix: np.ndarray
    white: np.ndarray
    block_samples: int
    blocks: int
    t_quantile: float

    @property
    def std(self) -> np.ndarray:
        """Standard deviations."""
        return np.sqrt(np.maximum(np.diag(self.matrix), 0.0))

    @property
    def colour_factor(self) -> np.ndarray:
        """Variance of each unknown over the textbook's: how much the colour widens it."""
        return np.diag(self.matrix) / np.maximum(np.diag(self.white), 1e-300)

    def correlation(self) -> np.ndarray:
        """Return the correlation matrix."""
        std = np.maximum(self.std, 1e-300)
        return self.matrix / np.outer(std, std)


def decorrelation_lag(series: np.ndarray, max_lag: int) -> int:
    """Return the first lag at which every column's autocorrelation is within ±0.05.

    Parameters
    ----------
    series : ndarray, shape (T, k)
        Columns of a time series.
    max_lag : int
        Largest lag looked at (returned if none decays).

    Returns
    -------
    int
    """
    x = series - series.mean(axis=0)
    length = x.shape[0]
    size = 1 << int(np.ceil(np.log2(2 * length)))
    spectrum = np.fft.rfft(x, size, axis=0)
    acf = np.fft.irfft(np.abs(spectrum) ** 2, size, axis=0)[: max_lag + 1]
    zero = acf[0]
    usable = zero > 0.0
    if not np.any(usable):
        return 1
    rho = acf[:, usable] / zero[usable]
    # |ρ|: an oscillating correlation (a loop's ringing) has not decayed where it crosses 0.
    below = np.all(np.abs(rho) < _DECAYED, axis=1)
    lags = np.flatnonzero(below[1:])
    return int(lags[0] + 1) if lags.size else max_lag


def sandwich_covariance(jacobian: list[np.ndarray], residual: list[np.ndarray]
                        ) -> Covariance:
    """Return the covariance of the least-squares unknowns for correlated residuals.

    Parameters
    ----------
    jacobian : list of ndarray, each (T_run, channels, n)
        Per run, the Jacobian of the weighted residuals.
    residual : list of ndarray, each (T_run, channels)
        Per run, the weighted residuals at the optimum.

    Returns
    -------
    Covariance
    """
    n = jacobian[0].shape[-1]
    flat_j = np.concatenate([j.reshape(-1, n) for j in jacobian])
    flat_r = np.concatenate([r.reshape(-1) for r in residual])
    information = flat_j.T @ flat_j
    bread = np.linalg.pinv(information)
    dof = max(flat_r.size - n, 1)
    white = bread * float(flat_r @ flat_r) / dof
    scores = [np.einsum("tcn,tc->tn", j, r) for j, r in zip(jacobian, residual, strict=True)]
    shortest = min(s.shape[0] for s in scores)
    lag = max(decorrelation_lag(s, shortest // 4) for s in scores)
    block = max(_MIN_BLOCK, _BLOCK_FACTOR * lag)
    # Enough blocks to estimate an n x n matrix: at least 3n of them.
    total = sum(s.shape[0] for s in scores)
    block = int(max(1, min(block, total // (3 * n + 3))))
    sums = []
    for s in scores:
        count = s.shape[0] // block
        if count:
            sums.append(s[: count * block].reshape(count, block, n).sum(axis=1))
    sums = np.concatenate(sums)
    blocks = sums.shape[0]
    centred = sums - sums.mean(axis=0)
    # Scale the blocks' sum of squares to the whole run (the samples left over at the
    # ends of runs) and correct for the mean taken out.
    used = blocks * block
    meat = centred.T @ centred * (total / used) * blocks / max(blocks - 1, 1)
    matrix = bread @ meat @ bread
    quantile = float(stats.t.ppf(0.975, max(blocks - 1, 1)))
    return Covariance(matrix=matrix, white=white, block_samples=block, blocks=blocks,
                      t_quantile=quantile)
