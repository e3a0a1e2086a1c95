"""The planned start of the feed-forward: from where the arm starts onto the reference.

The flatness feed-forward (:mod:`flexjoint_mj.feedforward`) makes the model follow a
reference *from the reference's own state*: at ``t = 0`` it assumes the springs
already carry gravity and the holding currents already flow. A scenario that starts
at rest (links at ``q0``, springs relaxed, no current) is far from that state: the
rotors still have to wind the springs by about 3.4 rad, and until they have, gravity
pulls the links down with nothing the feed-forward knows of. The feedback then sees
a sag of 2–5e-2 rad in the first half second.

The planned start removes that mismatch. The link angle is a flat output, so a path
of the links fixes every other signal; the plan is the reference plus an offset

    q_p(t) = q_d(t) + δ(t),   δ(t) = Σ_j p_j (t / T)^j   for 0 <= t <= T,  0 after,

a polynomial of degree 10 whose eleven coefficients meet eleven conditions:

* at ``t = 0``, ``δ`` and its first four derivatives make the model's flat state of
  ``q_p`` the start state itself: link angles and speeds, rotor angles (the spring
  torque ``K (r qm - q)``), rotor speeds (its rate) and currents (through the rotor
  acceleration, eq. (2)), solved in that order, each a linear equation with the
  inertia matrix ``D(q0)`` (:func:`initial_offsets`);
* at ``t = T``, ``δ`` and its first five derivatives vanish, so the plan joins the
  reference with every signal continuous, the voltage included, and from ``T`` on the
  feed-forward is exactly the flatness one.

The feed-forward of the plan is the flatness voltage of ``q_p``
(:func:`flexjoint_mj.feedforward.feedforward_voltages`). ``T`` is the shortest whole
number of control periods on a 10 ms grid whose planned voltages stay within a
budget, by default 90 % of the model's voltage limit (10 % left to the feedback):
a shorter start winds faster and sags less, the rotor speed and so the back-EMF
growing as ``T`` shrinks. On the paper's arm at rest at ``q0 = 0`` that is 0.26 s.

The plan leaves Coulomb friction out of the model over its own interval. At rest the
smoothed term ``c tanh(q' / eps)`` has the slope ``c / eps`` (500 N·m·s/rad with the
feed-forward's smoothing): a flat state from rest would need the links' third and
fourth derivatives in the thousands and rotor speeds far beyond what 40 V gives. The
real friction opposes the planned sag, so the arm sags less than planned; the
feedback sees the difference. Over ``[0, T]`` that holds for the reference's own
motion too (a reference moving from ``t = 0``, a sine, is fed forward without
friction until ``T``); from ``T`` on the flatness feed-forward keeps its own
friction model.

Everything here is numpy and pure: the plan depends on the reference's first
samples, the start state and the model, never on the plant that runs it (a study of
plant error keeps the nominal model's plan, as it keeps its feed-forward).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from flexjoint_mj.feedforward import FEEDFORWARD_COULOMB_EPS, feedforward_voltages, flat_signals
from flexjoint_mj.params import PAPER_PLANT, PlantParams

__all__ = [
    "PLAN_DEGREE",
    "PLAN_GRID_S",
    "PLAN_LONGEST_S",
    "DEFAULT_BUDGET_FRACTION",
    "StartPlan",
    "plan_model",
    "initial_offsets",
    "plan_start",
    "planned_feedforward_voltages",
]

PLAN_DEGREE = 10
"""Degree of the offset polynomial: 5 conditions at the start, 6 at the end."""

PLAN_GRID_S = 0.01
"""Step of the plan lengths tried, s."""

PLAN_LONGEST_S = 2.0
"""The longest plan tried, s; a start that needs more is refused."""

DEFAULT_BUDGET_FRACTION = 0.9
"""Share of the model's voltage limit the planned voltages may use."""

_START_ORDERS = 5  # δ, δ', δ'', δ''', δ'''' fixed at t = 0
_END_ORDERS = 6  # δ ... δ^(5) zero at t = T


@dataclasses.dataclass(frozen=True)
class StartPlan:
    """The offset of the planned start from the reference, and what it asks for.

    Attributes
    ----------
    duration_s : float
        ``T``, s: a whole number of control periods.
    coefficients : ndarray, shape (11, 2)
        ``p_j`` per joint, rad, of ``δ(t) = Σ p_j (t / T)^j`` (read only).
    peak_voltage_v : float
        The largest planned feed-forward voltage over ``[0, T]``, V.
    """

    duration_s: float
    coefficients: np.ndarray
    peak_voltage_v: float

    def offset_derivatives(self, time_s: np.ndarray, order: int = 4) -> np.ndarray:
        """Return ``δ`` and its first ``order`` derivatives at ``time_s``, ``(order + 1, N, 2)``.

        Zero from ``T`` on (where the polynomial and all of these derivatives vanish).
        """
        t = np.asarray(time_s, dtype=float).reshape(-1)
        s = np.clip(t / self.duration_s, 0.0, 1.0)
        degree = self.coefficients.shape[0] - 1
        out = np.zeros((order + 1, t.size, 2))
        for m in range(order + 1):
            for j in range(m, degree + 1):
                falling = math.factorial(j) / math.factorial(j - m)
                out[m] += falling * self.coefficients[j] * (s ** (j - m))[:, None]
            out[m] /= self.duration_s ** m
        out[:, t >= self.duration_s] = 0.0
        return out


def plan_model(model: PlantParams) -> PlantParams:
    """Return the model the plan is made with: ``model`` without Coulomb friction."""
    return dataclasses.replace(model, c=(0.0, 0.0))


def _torque(q: np.ndarray, dq: np.ndarray, higher: list[np.ndarray],
            model: PlantParams) -> np.ndarray:
    derivatives = np.stack([q, dq, *higher])[:, None, :]
    return flat_signals(derivatives, model, coulomb_eps=None)["tau"][:, 0, :]


def initial_offsets(reference: np.ndarray, start_state: np.ndarray,
                    model: PlantParams = PAPER_PLANT) -> np.ndarray:
    """Return ``δ^(m)(0)`` for ``m = 0 .. 4`` that put the plan's flat state on the start.

    Parameters
    ----------
    reference : ndarray, shape (5, 2)
        The reference and its first four derivatives at ``t = 0``.
    start_state : ndarray, shape (10,)
        The state the arm starts in, ``[q, qm, q', qm', i]``.
    model : PlantParams
        The plan's model (:func:`plan_model` of the nominal plant).

    Returns
    -------
    ndarray, shape (5, 2)
        Row ``m``: the offset's ``m``-th derivative at ``t = 0``, rad/s^m.
    """
    x0 = np.asarray(start_state, dtype=float)
    q, qm, dq, dqm, current = x0[0:2], x0[2:4], x0[4:6], x0[6:8], x0[8:10]
    r, stiffness = np.asarray(model.r), np.asarray(model.K)
    # The spring torque tau = K (r qm - q), its rate, and the rotor acceleration that
    # eq. (2) gives the start's current: J qm'' = Km i - B qm' - r tau.
    tau0 = stiffness * (r * qm - q)
    dtau0 = stiffness * (r * dqm - dq)
    ddqm0 = (np.asarray(model.Km) * current - np.asarray(model.B) * dqm - r * tau0) \
        / np.asarray(model.J)
    higher = [np.zeros(2), np.zeros(2), np.zeros(2)]  # the plan's q'', q''', q''''
    for j in range(3):
        def residual(value: np.ndarray, j: int = j) -> np.ndarray:
            trial = list(higher)
            trial[j] = value
            target = (tau0, dtau0, stiffness * (r * ddqm0 - trial[0]))[j]
            return _torque(q, dq, trial, model)[j] - target

        # tau^(j) is affine in the (j + 2)-th derivative with the matrix D(q0): two
        # unit steps give the matrix exactly, one solve the value.
        base = residual(np.zeros(2))
        matrix = np.column_stack([residual(np.eye(2)[i]) - base for i in range(2)])
        higher[j] = np.linalg.solve(matrix, -base)
    planned = np.stack([q, dq, *higher])
    return planned - np.asarray(reference, dtype=float)


def _coefficients(offsets: np.ndarray, duration_s: float) -> np.ndarray:
    p = np.zeros((PLAN_DEGREE + 1, 2))
    for m in range(_START_ORDERS):
        p[m] = offsets[m] * duration_s ** m / math.factorial(m)
    free = range(_START_ORDERS, PLAN_DEGREE + 1)

    def falling(j: int, m: int) -> float:
        return math.factorial(j) / math.factorial(j - m) if j >= m else 0.0

    # At s = 1: sum_j falling(j, m) p_j = 0 for m = 0 .. 5.
    matrix = np.array([[falling(j, m) for j in free] for m in range(_END_ORDERS)])
    known = np.array([[falling(j, m) for j in range(_START_ORDERS)]
                      for m in range(_END_ORDERS)]) @ p[:_START_ORDERS]
    p[_START_ORDERS:] = np.linalg.solve(matrix, -known)
    return p


def _plan_voltages(plan: StartPlan, derivatives: np.ndarray, period_s: float,
                   frictionless: PlantParams) -> np.ndarray:
    """The planned path's voltages over the plan's periods, ``(n, 2)``."""
    n = int(round(plan.duration_s / period_s))
    window = derivatives[:, :n + 1]
    time = np.arange(n + 1) * period_s
    path = window + plan.offset_derivatives(time)
    return feedforward_voltages(path, period_s, frictionless, coulomb_eps=None)[:n]


def plan_start(derivatives: np.ndarray, start_state: np.ndarray, period_s: float,
               model: PlantParams = PAPER_PLANT, *,
               budget_fraction: float = DEFAULT_BUDGET_FRACTION) -> StartPlan:
    """Return the shortest planned start whose voltages stay within the budget.

    Parameters
    ----------
    derivatives : ndarray, shape (5, N + 1, 2)
        The reference and its first four derivatives at ``t_k = k·period_s``.
    start_state : ndarray, shape (10,)
        The state the arm starts in, as the model sees it.
    period_s : float
        Control period, s.
    model : PlantParams
        The model the feed-forward believes in (the nominal plant).
    budget_fraction : float
        Share of ``model.voltage_limit`` the planned voltages may reach, in (0, 1].

    Returns
    -------
    StartPlan

    Raises
    ------
    ValueError
        On a budget outside ``(0, 1]``, or when no plan up to :data:`PLAN_LONGEST_S`
        (or the run's length) stays within it: the start is too far from the reference
        for the motors.
    """
    fraction = float(budget_fraction)
    if not (math.isfinite(fraction) and 0.0 < fraction <= 1.0):
        raise ValueError(f"budget_fraction = {budget_fraction!r}: must be in (0, 1]")
    period = float(period_s)
    budget = fraction * model.voltage_limit
    frictionless = plan_model(model)
    offsets = initial_offsets(derivatives[:, 0], start_state, frictionless)
    steps = derivatives.shape[1] - 1
    grid = max(1, int(round(PLAN_GRID_S / period)))
    longest = min(steps, int(math.floor(PLAN_LONGEST_S / period + 1e-9)))
    if longest < grid:
        raise ValueError(f"a planned start needs at least {grid * period:g} s of reference "
                         f"samples, got {steps * period:g} s")
    best = (math.inf, 0.0)
    for n in range(grid, longest + 1, grid):
        duration = n * period
        coefficients = _coefficients(offsets, duration)
        coefficients.setflags(write=False)
        trial = StartPlan(duration, coefficients, math.inf)
        peak = float(np.max(np.abs(_plan_voltages(trial, derivatives, period, frictionless))))
        if peak <= budget:
            return dataclasses.replace(trial, peak_voltage_v=peak)
        best = min(best, (peak, duration))
    raise ValueError(
        f"no planned start within {budget:g} V ({fraction:g} of the {model.voltage_limit:g} V "
        f"limit) up to {longest * period:g} s (the best, {best[1]:g} s long, asks "
        f"{best[0]:.0f} V): the arm starts too far from the reference for its motors; start "
        "it holding, or nearer")


def planned_feedforward_voltages(derivatives: np.ndarray, start_state: np.ndarray,
                                 period_s: float, model: PlantParams = PAPER_PLANT, *,
                                 budget_fraction: float = DEFAULT_BUDGET_FRACTION,
                                 coulomb_eps: float | None = FEEDFORWARD_COULOMB_EPS
                                 ) -> np.ndarray:
    """Return the period-mean feed-forward voltages with the planned start, V.

    The plan's voltages (:func:`plan_start`) over ``[0, T]``, then exactly
    :func:`flexjoint_mj.feedforward.feedforward_voltages` of the reference.

    Parameters
    ----------
    derivatives, start_state, period_s, model, budget_fraction
        As for :func:`plan_start`.
    coulomb_eps : float or None
        Smoothing of the Coulomb term after the plan, rad/s.

    Returns
    -------
    ndarray, shape (N + 1, 2)
        Not clipped, as the flatness feed-forward.
    """
    voltages = feedforward_voltages(derivatives, period_s, model, coulomb_eps=coulomb_eps)
    plan = plan_start(derivatives, start_state, period_s, model,
                      budget_fraction=budget_fraction)
    planned = _plan_voltages(plan, derivatives, float(period_s), plan_model(model))
    voltages[:planned.shape[0]] = planned
    return voltages
