"""Adaptive feed-forward: each motor's voltage equation identified while the arm runs.

The reference feed-forward (:mod:`flexjoint_mj.feedforward`) is computed from a
nominal model. Of the constants it believes in, the back-EMF constant is the one whose
error costs the most: the rotor turns fifty times faster than the link, so a 20 % error
in ``Kb`` leaves a voltage error of ``0.2·Kb·θm'`` (2.6 V at a link speed of 1 rad/s)
that follows the speed of the move, which an integral of the error cannot follow and
feedback on the link error only shrinks. With this module, a controller whose
feed-forward mode ends in ``"+adaptive"`` identifies each motor's voltage equation
online and corrects its feed-forward by what it finds.

The equation. Eliminating the (unmeasured) current between the circuit, ``u = R i +
L i' + Kb θm'``, and the rotor, ``J θm'' + B θm' + r K δ = Km i`` with the spring
deflection ``δ = r θm - q`` (eqs. (2), (7), (8); the same for both joints), gives

    u = a θm'' + b θm' + c δ + (L/Km)(J θm''' + B θm'' + r K δ'),
    a = R J / Km,   b = R B / Km + Kb,   c = R r K / Km,

linear in three coefficients, in signals the controller has: its own voltage and
the two encoders. The last term is dropped (``L/R`` is 0.6 ms, so it is a few per cent
of the others only above 50 Hz, which the filter below removes).

The estimator, per joint, once per control period ``T``, on measurement ``j`` (the
sample of ``t_j`` the controller sees, after any delay, paired with the voltage
``v_j-1`` the motor received over the period that ended there):

1. the rotor's mean speed over that period ``s_j = (θm_j - θm_j-1) / T`` (exact for
   the ``b`` term of the equation integrated over the period), its change
   ``(s_j - s_j-1) / T`` and the mean deflection ``(δ_j + δ_j-1) / 2`` form the
   regressor ``φ_j`` (from ``j = 2``), and ``y_j = v_j-1``;
2. ``y`` and ``φ`` both pass the same first-order low-pass ``z ← α z + (1 - α) x``
   (``α = exp(-2π f T)``, ``f`` = :data:`FILTER_CUTOFF_HZ`, from zero), which keeps the
   equation linear and removes the encoders' quantisation and the dropped term;
3. from ``j = 3``, recursive least squares with a Gaussian prior: the estimate
   ``θ = (a, b, c)`` starts at the nominal model's, with covariance
   ``diag((σ·θ_0)²)`` (``σ`` = :data:`PRIOR_SPREAD`), and each filtered sample
   updates it with an equation error of variance ``ν²`` (``ν`` =
   :data:`EQUATION_NOISE_V`): ``g = Pφ / (ν² + φᵀPφ)``, ``θ ← θ + g (y - φᵀθ)``,
   ``P ← P - g (Pφ)ᵀ``;
4. the feed-forward's correction for the next voltage (zero while the estimate is the
   prior, so until ``j = 3``):
   ``Δu = (b̂ - b_0) s_j + (ĉ - c_0) δ_j``, the back-EMF and spring-current terms the
   nominal model got wrong, at the speed and deflection the arm has. ``â`` is
   identified (it keeps the others unbiased) but not fed forward: it is ill-determined
   at these speeds and its term is under 0.1 V.

The voltage the estimator reads is what the motor received, after the plant's limit
(a drive measures its own output); a disturbance added to it is therefore seen. The
correction joins the feed-forward before the plant's limit, and the controller's
integral action (:mod:`flexjoint_mj.integral`) treats it as part of the feed-forward.

Every closed loop of the package applies it the same way, operation for operation:
the twin's numpy reference through :class:`Estimator`, here; the compiled kernel and
:func:`flexjoint_mj.closed_loop.run` (either plant) through its compiled scalar copy
(:class:`flexjoint_mj.twin.loop_kernels.JointEstimators`), which the tests hold to
this one. Its three settings are module constants, a
choice, measured in docs/deployable-control.md: they are not tuned per controller.

Pure numpy; no MuJoCo, no files.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from flexjoint_mj.params import PlantParams

__all__ = ["FILTER_CUTOFF_HZ", "EQUATION_NOISE_V", "PRIOR_SPREAD",
           "MotorEquation", "motor_equations", "filter_coefficient", "Estimator"]

FILTER_CUTOFF_HZ = 5.0
"""Cut-off of the regressor filter, Hz: above the moves' content (under 2 Hz), far below
the rotor's electromechanical corner (about 34 Hz) and the quantisation's noise."""

EQUATION_NOISE_V = 10.0
"""``ν``, the standard deviation assumed of the filtered equation's error, V. It sets how
fast the estimate leaves the prior: at a link speed of 0.5 rad/s (25 rad/s at the
rotor) each period adds ``25² / ν² ≈ 6`` to the information on ``b``, whose prior holds
``1 / (σ b_0)² ≈ 160``, so the data outweigh the prior after about 25 ms of a move."""

PRIOR_SPREAD = 0.3
"""``σ``, the prior's standard deviation relative to each nominal coefficient."""


@dataclasses.dataclass(frozen=True)
class MotorEquation:
    """One motor's voltage equation ``u = a θm'' + b θm' + c δ`` (module docstring).

    Attributes
    ----------
    inertia_v_s2_per_rad : float
        ``a = R J / Km``, V·s²/rad.
    damping_v_s_per_rad : float
        ``b = R B / Km + Kb``, V·s/rad.
    spring_v_per_rad : float
        ``c = R r K / Km``, V per rad of spring deflection (link side).
    gear_ratio : float
        ``r``: the deflection is ``r θm - q``.
    """

    inertia_v_s2_per_rad: float
    damping_v_s_per_rad: float
    spring_v_per_rad: float
    gear_ratio: float

    @property
    def coefficients(self) -> tuple[float, float, float]:
        """``(a, b, c)``, the estimator's starting point."""
        return (self.inertia_v_s2_per_rad, self.damping_v_s_per_rad, self.spring_v_per_rad)


def motor_equations(model: PlantParams) -> tuple[MotorEquation, MotorEquation]:
    """Return both joints' voltage equations as ``model`` has them.

    Parameters
    ----------
    model : PlantParams
        The model the feed-forward believes in.

    Returns
    -------
    tuple of MotorEquation
        Joint 1's and joint 2's.
    """
    first, second = (
        MotorEquation(inertia_v_s2_per_rad=model.R[j] * model.J[j] / model.Km[j],
                      damping_v_s_per_rad=model.R[j] * model.B[j] / model.Km[j] + model.Kb[j],
                      spring_v_per_rad=model.R[j] * model.r[j] * model.K[j] / model.Km[j],
                      gear_ratio=model.r[j])
        for j in (0, 1))
    return first, second


def filter_coefficient(period_s: float) -> float:
    """Return ``α = exp(-2π f T)`` of the regressor filter at control period ``T``, s."""
    return math.exp(-2.0 * math.pi * FILTER_CUTOFF_HZ * period_s)


class Estimator:
    """Both motors' estimators for a batch of runs, advanced one measurement at a time.

    Parameters
    ----------
    model : PlantParams
        The feed-forward's model: the prior's mean and the gear ratios.
    period_s : float
        The control period ``T``, s.
    runs : int
        Independent runs advanced together (the leading axis of every array).

    Notes
    -----
    Mutable on purpose: it is a run's memory, made fresh for each run by the loop that
    owns it. The arithmetic is the compiled kernel's, in the same order.
    """

    def __init__(self, model: PlantParams, period_s: float, runs: int) -> None:
        equations = motor_equations(model)
        self.period_s = float(period_s)
        self.alpha = filter_coefficient(self.period_s)
        self.noise_var = EQUATION_NOISE_V * EQUATION_NOISE_V
        self.nominal = np.array([e.coefficients for e in equations])  # (2, 3)
        self.gear_ratio = np.array([e.gear_ratio for e in equations])
        self.estimate = np.broadcast_to(self.nominal, (runs, 2, 3)).copy()
        self.covariance = np.zeros((runs, 2, 3, 3))
        for i in range(3):
            spread = PRIOR_SPREAD * self.nominal[:, i]
            self.covariance[:, :, i, i] = spread * spread
        self.filtered_voltage = np.zeros((runs, 2))
        self.filtered_regressor = np.zeros((runs, 2, 3))
        self.last_angle = np.zeros((runs, 2))
        self.last_deflection = np.zeros((runs, 2))
        self.last_speed = np.zeros((runs, 2))
        self.measurements = 0

    def update(self, link_rad: np.ndarray, rotor_rad: np.ndarray,
               voltage_v: np.ndarray) -> None:
        """Take measurement ``j`` (link and rotor angles) and the voltage ``v_j-1`` before it.

        Parameters
        ----------
        link_rad, rotor_rad : ndarray, shape (runs, 2)
            The measured link and rotor angles of sample ``j``, rad.
        voltage_v : ndarray, shape (runs, 2)
            The voltage the motors received over the period ending at ``t_j``, V
            (ignored for ``j = 0``).
        """
        j = self.measurements
        deflection = self.gear_ratio * rotor_rad - link_rad
        if j >= 1:
            period = self.period_s
            speed = (rotor_rad - self.last_angle) / period
            if j >= 2:
                a = self.alpha
                self.filtered_voltage = a * self.filtered_voltage + (1.0 - a) * voltage_v
                regressor = (
                    (speed - self.last_speed) / period, speed,
                    0.5 * (deflection + self.last_deflection))
                f = self.filtered_regressor
                for i in range(3):
                    f[..., i] = a * f[..., i] + (1.0 - a) * regressor[i]
                if j >= 3:
                    self._least_squares()
            self.last_speed = speed
        self.last_angle = np.array(rotor_rad, dtype=float)
        self.last_deflection = deflection
        self.measurements = j + 1

    def _least_squares(self) -> None:
        f, p, theta = self.filtered_regressor, self.covariance, self.estimate
        phi = (f[..., 0], f[..., 1], f[..., 2])
        pp = [p[..., i, 0] * phi[0] + p[..., i, 1] * phi[1] + p[..., i, 2] * phi[2]
              for i in range(3)]
        den = self.noise_var + phi[0] * pp[0] + phi[1] * pp[1] + phi[2] * pp[2]
        gain = [pp[i] / den for i in range(3)]
        residual = self.filtered_voltage - (theta[..., 0] * phi[0] + theta[..., 1] * phi[1]
                                            + theta[..., 2] * phi[2])
        for i in range(3):
            theta[..., i] = theta[..., i] + gain[i] * residual
        for i in range(3):
            for k in range(3):
                p[..., i, k] = p[..., i, k] - gain[i] * pp[k]

    def correction_v(self) -> np.ndarray:
        """Return the feed-forward's correction for the next voltage, ``(runs, 2)`` V.

        Zero until two measurements have given a speed (the module docstring, step 4).
        """
        if self.measurements < 2:
            return np.zeros_like(self.last_speed)
        return ((self.estimate[..., 1] - self.nominal[:, 1]) * self.last_speed
                + (self.estimate[..., 2] - self.nominal[:, 2]) * self.last_deflection)
