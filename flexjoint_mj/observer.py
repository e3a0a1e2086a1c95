"""Observer-based feedback: what the arm is doing, and what is pushing it, from its encoders.

The flatness feed-forward makes the *nominal* model follow the reference exactly; what the
model does not know (a voltage pulse, a payload, a wrong rotor inertia, a start away from
the reference) the feedback must correct. This module gives the feedback what it needs to
do that, as a loop feature any controller kind can use:

* a **planned full state** ``x_plan`` along the run (link and rotor angles, speeds and
  currents from the flat map, through the planned start when the controller plays one),
  so that the feedback acts on the state the feed-forward is driving, not the raw link
  reference;
* a **steady-state Kalman observer** in error coordinates ``δx = x - x_plan``, reading the
  link and rotor encoders only, of the ten states and of four disturbances modelled as
  random walks: a voltage at each motor's terminals and a torque on each link;
* the **state feedback** that acts on the estimate: ``u = -K_x δx̂ - K_d d̂ - K_i ξ``
  with ``ξ`` the integral of the measured link error. ``K_d`` cancels the estimated
  disturbances in steady state (the voltage that holds the links where the plan has them
  against them); ``K_x`` and ``K_i`` come from a discrete LQR (:func:`lqr_feedback`) or
  are zero, for a kind whose own law acts on the observed error.

The error model is the nominal model linearised at a holding state (without Coulomb
friction, whose slope at zero speed is a numerical artefact of its smoothing), discretised
exactly over one control period with the voltage held (zero-order hold). Its error along
the reference (inertia varying with ``q2``, gravity with ``q``, Coulomb friction) is what
the disturbance states absorb.

Per control period ``k`` the loop (:class:`ObserverRun`) does, with ``y`` the encoders'
link and rotor angles as the controller sees them::

    z   = z_pred + M (y - y_plan - C z_pred)            # correct with the measurement
    ξ   = ξ + T (q_plan - y_link)                        # unless the last command saturated
    u_o = -F z - K_i ξ                                   # F = [K_x, K_d]
    ... the kind's law adds its voltage for the observed error (q_plan - q̂, dq_plan - dq̂)
    z_pred = A z + B (sat(u_ctrl + u_ff) - u_ff)          # what the controller commanded

When the controller is told its measurement delay (``delay_s``), the estimate of
``t_{k-n}`` is carried forward over the ``n`` voltages commanded since (a predictor).

Everything here is numpy and scipy and pure: no MuJoCo, no files. The compiled twin
runs the same arithmetic in :mod:`flexjoint_mj.twin.loop_kernels`.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Mapping
from typing import Any

import numpy as np
import scipy.linalg

from flexjoint_mj.dynamics import holding_state, mass_matrix, state_derivative
from flexjoint_mj.params import PAPER_PLANT, PlantParams

__all__ = [
    "ObserverSettings",
    "ObserverDesign",
    "FeedbackGains",
    "LQRWeights",
    "N_ESTIMATE",
    "MEASURED_STATES",
    "linear_model",
    "design_observer",
    "disturbance_feedback",
    "lqr_feedback",
    "lqr_feedback_rows",
    "solve_riccati_batch",
    "no_state_feedback",
    "planned_states",
    "ObserverRun",
    "feedback_row",
    "observer_design",
    "controller_feedback",
    "observer_run",
]

N_ESTIMATE = 14
"""The observer's estimate: the ten states' errors, then the voltage disturbances (V) and
the link-torque disturbances (N·m) of joints 1 and 2."""

MEASURED_STATES = (0, 1, 2, 3)
"""What the encoders give, in the state order: link angles q1, q2, rotor angles qm1, qm2."""

_LINK_ANGLES = (0, 1)
_LINK_SPEEDS = (4, 5)


@dataclasses.dataclass(frozen=True)
class ObserverSettings:
    """How the observer is designed: what it assumes of the encoders and the disturbances.

    Attributes
    ----------
    link_noise_rad, rotor_noise_rad : float
        Standard deviation of the link and rotor encoder readings the design assumes, rad
        (> 0). The defaults are about one count of the realistic sensors (a 17-bit link
        encoder, 4.8e-5 rad; 16384 counts per rotor turn, 3.8e-4 rad), three times their
        quantisation's standard deviation (step/√12): a reading is trusted less than
        white noise of that size would be, since quantisation error is correlated from
        sample to sample when the arm moves slowly.
    voltage_disturbance_v : float
        Intensity of the random walk of each motor's voltage disturbance, V/√s (> 0):
        how fast the observer believes an unknown voltage can change.
    torque_disturbance_nm : float
        The same of each link's torque disturbance, N·m/√s (> 0).

    The defaults' disturbance intensities (1 V/√s, 1 N·m/√s) were chosen with the
    noise levels by a random search over all four on the tracking reference through
    the realistic sensors, with LQR weights searched beside them (docs/observer.md):
    they keep the voltages' total variation within 300 V per motor while the estimates
    settle within about 0.1 s of a step.
    delay_s : float
        The measurement delay the controller is told, s (>= 0, a whole number of control
        periods): the estimate is carried forward over it.
    operating_point_rad : (float, float)
        The link angles of the holding state the model is linearised at, rad.
    """

    link_noise_rad: float = 4.5e-5
    rotor_noise_rad: float = 3e-4
    voltage_disturbance_v: float = 1.0
    torque_disturbance_nm: float = 1.0
    delay_s: float = 0.0
    operating_point_rad: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self) -> None:
        for name in ("link_noise_rad", "rotor_noise_rad", "voltage_disturbance_v",
                     "torque_disturbance_nm"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"observer {name} = {value!r}: must be a positive number")
            object.__setattr__(self, name, float(value))
        delay = self.delay_s
        if not (isinstance(delay, (int, float)) and math.isfinite(delay) and delay >= 0):
            raise ValueError(f"observer delay_s = {delay!r}: must be a number of seconds >= 0")
        object.__setattr__(self, "delay_s", float(delay))
        point = tuple(self.operating_point_rad)
        if len(point) != 2 or not all(isinstance(v, (int, float)) and math.isfinite(v)
                                      for v in point):
            raise ValueError(f"observer operating_point_rad = {self.operating_point_rad!r}: "
                             "give two link angles, rad")
        object.__setattr__(self, "operating_point_rad", (float(point[0]), float(point[1])))

    def to_dict(self) -> dict[str, Any]:
        """Return the parameter-file form (every field, JSON-ready)."""
        values = dataclasses.asdict(self)
        values["operating_point_rad"] = list(self.operating_point_rad)
        return values

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], where: str = "observer") -> ObserverSettings:
        """Return the settings a parameter file's ``"observer"`` object gives.

        Raises
        ------
        ValueError
            On a key that is not a field, or a value a field refuses (naming ``where``).
        """
        if not isinstance(data, Mapping):
            raise ValueError(f"{where} is a {type(data).__name__}: give a JSON object")
        known = {field.name for field in dataclasses.fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ValueError(f"{where} has no key {', '.join(map(repr, unknown))} "
                             f"(its keys: {', '.join(sorted(known))})")
        values = dict(data)
        if "operating_point_rad" in values and isinstance(values["operating_point_rad"], list):
            values["operating_point_rad"] = tuple(values["operating_point_rad"])
        try:
            return cls(**values)
        except (TypeError, ValueError) as error:
            raise ValueError(f"{where}: {error}") from None


@dataclasses.dataclass(frozen=True, eq=False)
class ObserverDesign:
    """The discrete error model and the observer's steady-state gain (arrays read only).

    Attributes
    ----------
    transition : ndarray (14, 14)
        ``A``: one control period of the error model with its disturbances.
    input : ndarray (14, 2)
        ``B``: the effect of the held voltage's deviation from the feed-forward.
    output : ndarray (4, 14)
        ``C``: the link and rotor angles.
    gain : ndarray (14, 4)
        ``M``: the steady-state Kalman gain of the current (filtered) estimate.
    covariance : ndarray (14, 14)
        The steady-state covariance of the predicted estimate, the Riccati solution.
    period_s : float
        The control period the model is discretised over, s.
    delay_steps : int
        The told measurement delay in control periods.
    """

    transition: np.ndarray
    input: np.ndarray
    output: np.ndarray
    gain: np.ndarray
    covariance: np.ndarray
    period_s: float
    delay_steps: int


@dataclasses.dataclass(frozen=True, eq=False)
class FeedbackGains:
    """The observer-based feedback ``u = -state z - integral ξ`` (arrays read only).

    Attributes
    ----------
    state : ndarray (2, 14)
        ``F = [K_x, K_d]``: V per unit of the estimate's entries.
    integral : ndarray (2, 2)
        ``K_i``: V per rad·s of the measured link errors' integral.
    """

    state: np.ndarray
    integral: np.ndarray


@dataclasses.dataclass(frozen=True)
class LQRWeights:
    """The quadratic cost of :func:`lqr_feedback`, per joint (each > 0).

    ``Σ_k Σ_j angle_j e_j² + speed_j ė_j² + integral_j ξ_j² + effort_j δu_j²`` with ``e`` the
    link-angle error (rad), ``ė`` its speed (rad/s), ``ξ`` its integral (rad·s) and ``δu``
    the feedback voltage (V); the rotor angles, speeds and currents carry a small fixed
    weight (:data:`_ROTOR_WEIGHT`) so that the cost is definite.
    """

    angle: tuple[float, float]
    speed: tuple[float, float]
    integral: tuple[float, float]
    effort: tuple[float, float] = (1.0, 1.0)

    def __post_init__(self) -> None:
        for field in dataclasses.fields(self):
            pair = tuple(getattr(self, field.name))
            if len(pair) != 2 or not all(math.isfinite(v) and v > 0 for v in pair):
                raise ValueError(f"LQR weight {field.name} = {pair!r}: two positive numbers")
            object.__setattr__(self, field.name, (float(pair[0]), float(pair[1])))


_ROTOR_WEIGHT = 1e-6
"""Weight of the rotor states and currents in the LQR cost (their units squared)."""


def _frozen(array: np.ndarray) -> np.ndarray:
    array = np.ascontiguousarray(array, dtype=float)
    array.setflags(write=False)
    return array


def linear_model(model: PlantParams = PAPER_PLANT, operating_point_rad=(0.0, 0.0)
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return the model linearised at the holding state: ``ẋ = A x + B u + E τ_d``.

    Coulomb friction is left out (its smoothed slope at zero speed would be a damping of
    ``c/ε``, thousands of N·m·s/rad, that a moving arm never has). The Jacobians are
    central differences of :func:`flexjoint_mj.dynamics.state_derivative`; every term
    but gravity's and the inertia's is linear, so their error is that of the differences
    on those smooth terms (below 1e-9 relative).

    Parameters
    ----------
    model : PlantParams
        The controller's model.
    operating_point_rad : (float, float)
        The held link angles, rad.

    Returns
    -------
    a, b, e : ndarray
        ``(10, 10)``, ``(10, 2)`` (per V) and ``(10, 2)`` (per N·m on each link).
    """
    frictionless = dataclasses.replace(model, c=(0.0, 0.0))
    x0 = holding_state(np.asarray(operating_point_rad, dtype=float), frictionless)
    u0 = np.asarray(model.R) * x0[8:10]
    a = np.empty((10, 10))
    for i in range(10):
        h = 1e-6 * max(1.0, abs(x0[i]))
        step = np.zeros(10)
        step[i] = h
        a[:, i] = (state_derivative(x0 + step, u0, frictionless)
                   - state_derivative(x0 - step, u0, frictionless)) / (2.0 * h)
    b = np.zeros((10, 2))
    b[8, 0], b[9, 1] = 1.0 / model.L[0], 1.0 / model.L[1]
    e = np.zeros((10, 2))
    e[4:6, :] = np.linalg.inv(mass_matrix(x0[0:2], frictionless))
    return a, b, e


def _discrete_error_model(model: PlantParams, period_s: float, operating_point_rad
                          ) -> tuple[np.ndarray, np.ndarray]:
    """``A (14, 14)`` and ``B (10, 2)`` of one held period, disturbances as random walks.

    Kept for the last few models asked (a swarm designs thousands of gains on one model).
    """
    return _held_model(model, float(period_s), tuple(float(v) for v in operating_point_rad))


@functools.lru_cache(maxsize=32)
def _held_model(model: PlantParams, period_s: float, operating_point_rad: tuple[float, float]
                ) -> tuple[np.ndarray, np.ndarray]:
    a, b, e = linear_model(model, operating_point_rad)
    inputs = np.hstack([b, b, e])  # the voltage, the voltage disturbance, the torque one
    block = np.zeros((16, 16))
    block[:10, :10] = a * period_s
    block[:10, 10:] = inputs * period_s
    held = scipy.linalg.expm(block)  # exact zero-order hold of the continuous model
    transition = np.eye(N_ESTIMATE)
    transition[:10, :10] = held[:10, :10]
    transition[:10, 10:] = held[:10, 12:16]
    return _frozen(transition), _frozen(held[:10, 10:12])


def _output_matrix() -> np.ndarray:
    c = np.zeros((len(MEASURED_STATES), N_ESTIMATE))
    for row, column in enumerate(MEASURED_STATES):
        c[row, column] = 1.0
    return c


def design_observer(model: PlantParams, period_s: float,
                    settings: ObserverSettings = ObserverSettings()) -> ObserverDesign:
    """Return the error model and the steady-state Kalman gain of the observer.

    The process noise is that of the disturbances' random walks over a period
    (``intensity² T``) plus a small share on the states (1e-3 of the voltage
    disturbance's effect, so that the Riccati equation is well posed); the measurement
    noise is the encoders' (:class:`ObserverSettings`). The gain is that of the filtered
    estimate, ``M = P Cᵀ (C P Cᵀ + V)⁻¹``, with ``P`` the stabilising solution of the
    filter's discrete Riccati equation (``scipy.linalg.solve_discrete_are``).

    Parameters
    ----------
    model : PlantParams
        The controller's model.
    period_s : float
        Control period, s.
    settings : ObserverSettings
        Noise and disturbance assumptions, the told delay and the operating point.

    Returns
    -------
    ObserverDesign

    Raises
    ------
    ValueError
        If the told delay is not a whole number of periods.
    """
    period = float(period_s)
    delay_steps = round(settings.delay_s / period)
    if abs(delay_steps * period - settings.delay_s) > 1e-9 * max(period, settings.delay_s):
        raise ValueError(f"observer delay_s = {settings.delay_s!r}: must be a whole number "
                         f"of {period:g} s control periods")
    transition, voltage = _discrete_error_model(model, period, settings.operating_point_rad)
    b = np.zeros((N_ESTIMATE, 2))
    b[:10] = voltage
    c = _output_matrix()
    rates = np.array([settings.voltage_disturbance_v] * 2 + [settings.torque_disturbance_nm] * 2)
    process = np.zeros((N_ESTIMATE, N_ESTIMATE))
    process[10:, 10:] = np.diag(rates**2 * period)
    through = transition[:10, 10:12]
    process[:10, :10] = 1e-6 * (through @ through.T) * settings.voltage_disturbance_v**2 * period
    process[:10, :10] += 1e-18 * np.eye(10)
    noise = np.diag([settings.link_noise_rad**2] * 2 + [settings.rotor_noise_rad**2] * 2)
    covariance = scipy.linalg.solve_discrete_are(transition.T, c.T, process, noise)
    covariance = 0.5 * (covariance + covariance.T)
    gain = covariance @ c.T @ np.linalg.inv(c @ covariance @ c.T + noise)
    return ObserverDesign(_frozen(transition), _frozen(b), _frozen(c), _frozen(gain),
                          _frozen(covariance), period, int(delay_steps))


def disturbance_feedback(model: PlantParams, operating_point_rad, state_gain: np.ndarray
                         ) -> np.ndarray:
    """Return ``K_d (2, 4)``: the feedback on the disturbance estimates that cancels them.

    In steady state under constant disturbances ``d`` the links must stay where the plan
    has them (``δq = 0``, no speeds): the continuous model's equilibrium then fixes the
    rotor angles' and currents' shift ``δx_ss = N_x d`` and the voltage ``u_ss = N_u d``
    that holds it. Feedback ``u = u_ss - K_x (δx̂ - δx_ss)`` is ``-K_x δx̂ - K_d d̂`` with
    ``K_d = -(N_u + K_x N_x)``.

    Parameters
    ----------
    model : PlantParams
        The controller's model.
    operating_point_rad : (float, float)
        The linearisation's held link angles, rad.
    state_gain : ndarray (2, 10)
        ``K_x`` (zeros for a kind whose own law acts on the observed error).

    Returns
    -------
    ndarray (2, 4)
    """
    shift, holding = _steady_maps(model, tuple(float(v) for v in operating_point_rad))
    return -(holding + np.asarray(state_gain) @ shift)


@functools.lru_cache(maxsize=32)
def _steady_maps(model: PlantParams, operating_point_rad: tuple[float, float]
                 ) -> tuple[np.ndarray, np.ndarray]:
    """``N_x (10, 4)`` and ``N_u (2, 4)`` of :func:`disturbance_feedback`."""
    a, b, e = linear_model(model, operating_point_rad)
    forcing = np.hstack([b, e])  # the disturbances' columns: voltage (2), link torque (2)
    # Unknowns: rotor angles (2, 3), currents (8, 9) and the voltage u (2); equations: the
    # derivatives of the link and rotor speeds and of the currents vanish.
    rows = [4, 5, 6, 7, 8, 9]
    unknown = np.hstack([a[rows][:, [2, 3, 8, 9]], b[rows]])
    solution = np.linalg.solve(unknown, -forcing[rows])  # (6, 4): per unit disturbance
    shift = np.zeros((10, 4))
    shift[[2, 3, 8, 9]] = solution[0:4]
    return _frozen(shift), _frozen(solution[4:6])


def lqr_feedback(model: PlantParams, period_s: float, weights: LQRWeights,
                 operating_point_rad=(0.0, 0.0)) -> FeedbackGains:
    """Return the LQR state feedback with integral action on the link errors.

    The discrete error model (:func:`design_observer`'s, without the disturbances)
    with the integral ``ξ_{k+1} = ξ_k + T (q_plan - q)_k`` appended, and the cost of
    :class:`LQRWeights`; ``K = (R + Bᵀ P B)⁻¹ Bᵀ P A`` with ``P`` the stabilising
    solution of the discrete Riccati equation (:func:`lqr_feedback_rows`, which solves
    many at once). The disturbance part is :func:`disturbance_feedback` of the state gain.

    Parameters
    ----------
    model : PlantParams
        The controller's model.
    period_s : float
        Control period, s.
    weights : LQRWeights
        The cost's weights.
    operating_point_rad : (float, float)
        The linearisation's held link angles, rad.

    Returns
    -------
    FeedbackGains
    """
    w = weights
    row = np.array([[w.angle[0], w.speed[0], w.integral[0], w.effort[0],
                     w.angle[1], w.speed[1], w.integral[1], w.effort[1]]])
    packed = lqr_feedback_rows(model, period_s, row, operating_point_rad)[0]
    return FeedbackGains(_frozen(packed[:, :N_ESTIMATE]), _frozen(packed[:, N_ESTIMATE:]))


def _lqr_system(model: PlantParams, period_s: float, operating_point_rad
                ) -> tuple[np.ndarray, np.ndarray]:
    """``A (12, 12)``, ``B (12, 2)``: the held error model with the links' error integral."""
    period = float(period_s)
    transition, voltage = _discrete_error_model(model, period, operating_point_rad)
    a = np.zeros((12, 12))
    a[:10, :10] = transition[:10, :10]
    a[10:, 10:] = np.eye(2)
    a[10, 0], a[11, 1] = -period, -period
    b = np.zeros((12, 2))
    b[:10] = voltage
    return a, b


_DOUBLING_STEPS = 80
"""At most this many doubling steps (each squares the closed loop's decay; 40 suffice for a
slowest closed-loop pole of 1 - 1e-9 per period)."""


def solve_riccati_batch(a: np.ndarray, b: np.ndarray, cost: np.ndarray, effort: np.ndarray
                        ) -> np.ndarray:
    """Return the stabilising solutions ``P (S, n, n)`` of S discrete Riccati equations.

    ``P = Aᵀ P A - Aᵀ P B (R + Bᵀ P B)⁻¹ Bᵀ P A + Q`` for one ``A (n, n)``, ``B (n, m)`` and
    S cost pairs ``Q (S, n, n)``, ``R (S, m, m)``, by the structure-preserving doubling
    algorithm (Chu, Fan, Lin and Wang, "Structure-preserving algorithms for periodic
    discrete-time algebraic Riccati equations", Int. J. Control 77, 2004): with
    ``G = B R⁻¹ Bᵀ``, ``A_{k+1} = A_k (I + G_k H_k)⁻¹ A_k``, ``G_{k+1} = G_k + A_k (I + G_k
    H_k)⁻¹ G_k A_kᵀ``, ``H_{k+1} = H_k + A_kᵀ H_k (I + G_k H_k)⁻¹ A_k``, and ``H_k → P``
    quadratically when ``(A, B)`` is stabilisable and ``(A, Q)`` detectable. Batched in
    numpy's stacked linear algebra, a swarm's 150 designs cost about what one call of
    ``scipy.linalg.solve_discrete_are`` does; the tests check the two agree.

    Raises
    ------
    ValueError
        If the iteration has not converged (an unstabilisable system or a cost that is
        not definite enough).
    """
    count, n = cost.shape[0], a.shape[0]
    a_k = np.broadcast_to(a, (count, n, n)).copy()
    g_k = b @ np.linalg.solve(effort, np.broadcast_to(b.T, (count,) + b.T.shape))
    h_k = np.array(cost, dtype=float)
    identity = np.eye(n)
    for _ in range(_DOUBLING_STEPS):
        inverse = np.linalg.inv(identity + g_k @ h_k)
        a_inverse = a_k @ inverse
        g_next = g_k + a_inverse @ g_k @ np.swapaxes(a_k, 1, 2)
        h_next = h_k + np.swapaxes(a_k, 1, 2) @ h_k @ inverse @ a_k
        a_k = a_inverse @ a_k
        change = np.max(np.abs(h_next - h_k), axis=(1, 2)) / np.max(np.abs(h_next), axis=(1, 2))
        g_k, h_k = g_next, h_next
        if np.all(change <= 1e-14):
            return 0.5 * (h_k + np.swapaxes(h_k, 1, 2))
    raise ValueError("the LQR design did not converge: check that the weights are positive "
                     "and finite")


def lqr_feedback_rows(model: PlantParams, period_s: float, weights: np.ndarray,
                      operating_point_rad=(0.0, 0.0)) -> np.ndarray:
    """Return the LQR feedback of S weight rows, ``(S, 2, 16)`` (see :func:`lqr_feedback`).

    Parameters
    ----------
    model : PlantParams
        The controller's model.
    period_s : float
        Control period, s.
    weights : ndarray (S, 8)
        Per row ``[angle1, speed1, integral1, effort1, angle2, speed2, integral2,
        effort2]`` (:class:`LQRWeights` joint by joint).
    operating_point_rad : (float, float)
        The linearisation's held link angles, rad.

    Returns
    -------
    ndarray (S, 2, 16)
        Per row and joint the state gains (14, the disturbances' cancellation included)
        and the integral gains (2), as :func:`feedback_row` packs them.
    """
    rows = np.asarray(weights, dtype=float).reshape(-1, 2, 4)
    count = rows.shape[0]
    a, b = _lqr_system(model, period_s, operating_point_rad)
    diagonal = np.full((count, 12), _ROTOR_WEIGHT)
    diagonal[:, list(_LINK_ANGLES)] = rows[:, :, 0]
    diagonal[:, list(_LINK_SPEEDS)] = rows[:, :, 1]
    diagonal[:, 10:12] = rows[:, :, 2]
    cost = diagonal[:, :, None] * np.eye(12)
    effort = rows[:, :, 3][:, :, None] * np.eye(2)
    riccati = solve_riccati_batch(a, b, cost, effort)
    gain = np.linalg.solve(effort + b.T @ riccati @ b, b.T @ riccati @ a)  # (S, 2, 12)
    shift, holding = _steady_maps(model, tuple(float(v) for v in operating_point_rad))
    packed = np.zeros((count, 2, N_ESTIMATE + 2))
    packed[:, :, :10] = gain[:, :, :10]
    packed[:, :, 10:N_ESTIMATE] = -(holding + gain[:, :, :10] @ shift)
    packed[:, :, N_ESTIMATE:] = gain[:, :, 10:12]
    return packed


def no_state_feedback(model: PlantParams, operating_point_rad=(0.0, 0.0)) -> FeedbackGains:
    """Return the feedback of a kind whose own law acts on the observed error.

    No state or integral gain; only the disturbance cancellation of
    :func:`disturbance_feedback` (with ``K_x = 0``).
    """
    state = np.zeros((2, N_ESTIMATE))
    state[:, 10:] = disturbance_feedback(model, operating_point_rad, np.zeros((2, 10)))
    return FeedbackGains(_frozen(state), _frozen(np.zeros((2, 2))))


def planned_states(mode: str, scenario: Any, model: PlantParams) -> np.ndarray:
    """Return the model's full state along the run the feed-forward plays, ``(N + 1, 10)``.

    ``"flatness+start"`` (with or without ``"+adaptive"``): over the planned start the
    state of the planned path (the plan's frictionless model, as its voltages), then the
    reference's; any other mode: the reference's
    (:func:`flexjoint_mj.feedforward.desired_state`).

    Parameters
    ----------
    mode : str
        The controller's feed-forward mode.
    scenario : Scenario
        The run's scenario.
    model : PlantParams
        The controller's model.

    Returns
    -------
    ndarray (N + 1, 10), read only.
    """
    from flexjoint_mj.feedforward import desired_state, planned_voltages_mode
    from flexjoint_mj.scenarios import with_duration
    from flexjoint_mj.start_plan import PLAN_LONGEST_S, plan_model, plan_start

    derivatives = scenario.reference_derivatives(4)
    states = desired_state(derivatives, model)
    if planned_voltages_mode(mode) == "flatness+start":
        # The plan as the feed-forward makes it: on at least the longest plan's samples.
        period = scenario.control_period_s
        longest = math.ceil(PLAN_LONGEST_S / period - 1e-9) * period
        longer = scenario if scenario.duration_s >= longest else with_duration(scenario,
                                                                               longest)
        plan = plan_start(longer.reference_derivatives(4), longer.initial_state(model),
                          period, model)
        n = min(int(round(plan.duration_s / period)) + 1, states.shape[0])
        path = derivatives[:, :n] + plan.offset_derivatives(np.arange(n) * period)
        states[:n] = desired_state(path, plan_model(model), coulomb_eps=None)
    return _frozen(states)


class ObserverRun:
    """The observer and feedback of B runs, period by period (the numpy loops' form).

    Parameters
    ----------
    design : ObserverDesign
    feedback : ndarray (B, 2, 16)
        Each run's state (14) and integral (2) gains per joint
        (:class:`FeedbackGains` as :func:`feedback_row` packs it).
    planned : ndarray (N + 1, 10)
        The planned states of the runs.
    feedforward : ndarray (N + 1, 2)
        The controllers' own feed-forward voltages (no disturbance), V.
    voltage_limit : float
        The motors' limit the controllers know, V.
    """

    def __init__(self, design: ObserverDesign, feedback: np.ndarray,
                 planned: np.ndarray, feedforward: np.ndarray, voltage_limit: float) -> None:
        runs = feedback.shape[0]
        self.design = design
        self.state_gain = np.ascontiguousarray(feedback[:, :, :N_ESTIMATE])
        self.integral_gain = np.ascontiguousarray(feedback[:, :, N_ESTIMATE:])
        self.planned, self.feedforward = planned, feedforward
        self.limit = float(voltage_limit)
        self.filtered = np.zeros((runs, N_ESTIMATE))  # the estimate of the last sample seen
        self.sample = -1  # that sample; none yet
        self.integral = np.zeros((runs, 2))
        self.deviations = np.zeros((planned.shape[0], runs, 2))  # δu commanded, by period
        self.saturated = np.zeros(runs, dtype=bool)

    def feedback_voltage(self, k: int, angles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Take the measurement the controllers see at ``t_k`` and return the feedback.

        With a told delay of ``n`` periods the measurement is that of ``t_{k-n}`` (of
        ``t_0`` while ``k < n``); it corrects the estimate once, when it is new.

        Parameters
        ----------
        k : int
            The control period.
        angles : ndarray (B, 4)
            Link and rotor angles as the controllers see them (q1, q2, qm1, qm2), rad.

        Returns
        -------
        voltage : ndarray (B, 2)
            ``-F ẑ_k - K_i ξ``, V.
        observed : ndarray (B, 4)
            The observed link angles and speeds at ``t_k``: ``q̂1, q̂2, dq̂1, dq̂2``.
        """
        design = self.design
        sample = max(k - design.delay_steps, 0)
        if sample > self.sample:
            estimate = self.filtered
            if sample > 0:  # from the last sample's (t_0's prior is the plan itself)
                estimate = self._propagated(estimate, self.deviations[sample - 1])
            innovation = angles - self.planned[sample, 0:4] - estimate[:, 0:4]
            self.filtered = estimate + _ordered_product(design.gain, innovation)
            self.sample = sample
            self.integral = np.where(self.saturated[:, None], self.integral,
                                     self.integral + design.period_s * (
                                         self.planned[sample, 0:2] - angles[:, 0:2]))
        current = self.filtered
        for i in range(self.sample, k):  # carry it forward to t_k
            current = self._propagated(current, self.deviations[i])
        integral = self.integral
        voltage = -(_ordered_product(self.state_gain, current)
                    + (integral[:, 0:1] * self.integral_gain[:, :, 0]
                       + integral[:, 1:2] * self.integral_gain[:, :, 1]))
        plan = self.planned[k]
        observed = current[:, [0, 1, 4, 5]] + plan[[0, 1, 4, 5]]
        return voltage, observed

    def _propagated(self, estimate: np.ndarray, deviation: np.ndarray) -> np.ndarray:
        """``A z + B δu`` of every run."""
        b = self.design.input
        return (_ordered_product(self.design.transition, estimate)
                + (deviation[:, 0:1] * b[:, 0] + deviation[:, 1:2] * b[:, 1]))

    def commanded_voltage(self, k: int, total: np.ndarray) -> None:
        """Keep the voltages ``(B, 2)`` the controllers commanded over period ``k``.

        ``total`` is each controller's voltage plus its feed-forward (and any correction of
        its own), before the motors' limit; the disturbance is not in it.
        """
        held = np.clip(total, -self.limit, self.limit)
        self.saturated = np.any(held != total, axis=-1)
        self.deviations[k] = held - self.feedforward[k]


def _ordered_product(matrix: np.ndarray, vectors: np.ndarray) -> np.ndarray:
    """``matrix @ vector`` of every row of ``vectors`` ``(B, m)``, summed over ``m`` in order.

    ``matrix`` is ``(n, m)``, or ``(B, n, m)``: one per row. The sum runs from the first
    term to the last, as the compiled loop sums it, so that both loops give the same bits
    (BLAS sums in blocks of its own choosing; with quantised encoders one last bit can
    flip a count, and the loops then part by a count's worth of voltage).
    """
    total = np.zeros(vectors.shape[:1] + matrix.shape[-2:-1])
    for j in range(matrix.shape[-1]):
        total = total + vectors[:, j:j + 1] * matrix[..., j]
    return total


def feedback_row(gains: FeedbackGains) -> np.ndarray:
    """Return ``gains`` packed as one run's ``(2, 16)`` row: state gains, integral gains."""
    return np.hstack([gains.state, gains.integral])


@functools.lru_cache(maxsize=32)
def _design(model: PlantParams, period_s: float, settings: ObserverSettings) -> ObserverDesign:
    return design_observer(model, period_s, settings)


def observer_design(model: PlantParams, period_s: float, settings: ObserverSettings
                    ) -> ObserverDesign:
    """Return :func:`design_observer`'s result, kept for the last few designs asked.

    A tuning evaluates thousands of batches with one model and one setting; the design
    (a Riccati solution) depends on nothing else.
    """
    return _design(model, float(period_s), settings)


def controller_feedback(controller: Any, model: PlantParams, period_s: float
                        ) -> FeedbackGains | None:
    """Return the observer-based feedback a controller asks for, or None for none.

    A controller asks for it with an ``observer`` attribute (:class:`ObserverSettings`,
    None for none); its ``observer_feedback(model, period_s) -> FeedbackGains`` gives the
    state feedback (the LQR kind's), and without one the feedback is
    :func:`no_state_feedback` (the disturbances' cancellation, the kind's own law acting
    on the observed error).
    """
    settings = getattr(controller, "observer", None)
    if settings is None:
        return None
    if not isinstance(settings, ObserverSettings):
        raise ValueError(f"the controller's observer is a {type(settings).__name__}: give "
                         "ObserverSettings or None")
    own = getattr(controller, "observer_feedback", None)
    if callable(own):
        return own(model, period_s)
    return no_state_feedback(model, settings.operating_point_rad)


def observer_run(controller: Any, scenario: Any, model: PlantParams,
                 feedforward: np.ndarray) -> ObserverRun | None:
    """Return the per-step observer of a controller's run, or None if it has none.

    Parameters
    ----------
    controller : controller
        Any kind's controller (see :func:`controller_feedback`).
    scenario : Scenario
        The run's scenario.
    model : PlantParams
        The controller's model.
    feedforward : ndarray (N + 1, 2)
        The controller's own feed-forward voltages, V.
    """
    feedback = controller_feedback(controller, model, scenario.control_period_s)
    if feedback is None:
        return None
    design = observer_design(model, scenario.control_period_s, controller.observer)
    planned = planned_states(getattr(controller, "feedforward", "none"), scenario, model)
    return ObserverRun(design, feedback_row(feedback)[None], planned, feedforward,
                       model.voltage_limit)
