"""Closed-loop scenarios of the paper's section 7, as data in a registry.

A :class:`Scenario` fixes what a closed-loop run needs besides the plant and the
controller: the reference trajectory, the initial link angles and how the arm is
held there (``start``: at rest with relaxed springs, or holding its pose against
gravity), the duration and the control period. Each scenario is registered next to
its definition with :func:`register`; command lines take their ``--scenario``
choices from :func:`scenario_names`.

References are small frozen callables, vectorised over time: ``reference(t)``
returns ``(q_ref, dq_ref, ddq_ref)``, each of shape ``t.shape + (2,)`` in rad,
rad/s and rad/s². Each joint's path is one of :class:`ConstantPath`,
:class:`SinePath`, :class:`MinimumJerkPath` or :class:`SmoothMovePath`, and
:class:`JointReference` pairs two of them. Every path also gives its time
derivatives of any order analytically, ``derivatives(t, order)`` (row ``j`` the
``j``-th derivative, rad/s^j), which the reference feed-forward needs
(:mod:`flexjoint_mj.feedforward`: up to the fourth).
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import types
from collections.abc import Callable, Mapping

import numpy as np

from flexjoint_mj.dynamics import holding_state, rest_state
from flexjoint_mj.params import PAPER_PLANT, PlantParams
from flexjoint_mj.signals import as_finite, sampled_pair, whole_periods

__all__ = [
    "ConstantPath",
    "SinePath",
    "MinimumJerkPath",
    "SmoothMovePath",
    "JointReference",
    "STARTS",
    "Scenario",
    "SCENARIOS",
    "register",
    "get_scenario",
    "scenario_names",
    "with_duration",
    "with_start",
]

Reference = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]]

STARTS = ("rest", "holding")
"""How a scenario's arm starts at ``q0``: ``"rest"``, springs relaxed, no current (the
paper's scenarios); ``"holding"``, the static equilibrium at ``q0``, springs wound
against gravity and the holding currents flowing
(:func:`flexjoint_mj.dynamics.holding_state`)."""


def _order(order) -> int:
    if isinstance(order, bool) or not isinstance(order, int) or order < 0:
        raise ValueError(f"order = {order!r}: give a whole number of derivatives >= 0")
    return order


@dataclasses.dataclass(frozen=True)
class ConstantPath:
    """A joint held at one angle: ``q = value``, zero velocity and acceleration.

    Attributes
    ----------
    value : float
        The angle, rad.
    """

    value: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "value", as_finite("ConstantPath.value", self.value))

    def __call__(self, t):
        """Return ``(q, dq, ddq)`` at the times ``t`` (s), each of ``t``'s shape.

        Units are rad, rad/s and rad/s².
        """
        t = np.asarray(t, dtype=float)
        zero = np.zeros(t.shape)
        return zero + self.value, zero, zero.copy()

    def derivatives(self, t, order: int):
        """Return the angle and its first ``order`` derivatives, ``(order + 1,) + t.shape``.

        Parameters
        ----------
        t : array_like
            Times, s.
        order : int
            Highest derivative.

        Returns
        -------
        ndarray
            Row 0 the angle (rad), the others zero.
        """
        t = np.asarray(t, dtype=float)
        out = np.zeros((_order(order) + 1,) + t.shape)
        out[0] = self.value
        return out


@dataclasses.dataclass(frozen=True)
class SinePath:
    """A sinusoid ``q = offset + amplitude * sin(omega * t + phase)``.

    Attributes
    ----------
    amplitude : float
        Amplitude, rad.
    omega : float
        Angular frequency, rad/s.
    phase : float
        Phase at t = 0, rad.
    offset : float
        Mean angle, rad.
    """

    amplitude: float = 1.0
    omega: float = 1.0
    phase: float = 0.0
    offset: float = 0.0

    def __post_init__(self) -> None:
        for field in dataclasses.fields(self):
            value = as_finite(f"SinePath.{field.name}", getattr(self, field.name))
            object.__setattr__(self, field.name, value)

    def __call__(self, t):
        """Return ``(q, dq, ddq)`` at the times ``t`` (s), each of ``t``'s shape.

        Units are rad, rad/s and rad/s².
        """
        angle = self.omega * np.asarray(t, dtype=float) + self.phase
        sine, cosine = np.sin(angle), np.cos(angle)
        return (
            self.offset + self.amplitude * sine,
            self.amplitude * self.omega * cosine,
            -self.amplitude * self.omega**2 * sine,
        )

    def derivatives(self, t, order: int):
        """Return the angle and its first ``order`` derivatives, ``(order + 1,) + t.shape``.

        Parameters
        ----------
        t : array_like
            Times, s.
        order : int
            Highest derivative.

        Returns
        -------
        ndarray
            Row ``j``: ``A ω^j sin(ωt + φ + jπ/2)`` (plus the offset in row 0), rad/s^j.
        """
        angle = self.omega * np.asarray(t, dtype=float) + self.phase
        sine, cosine = np.sin(angle), np.cos(angle)
        out = np.empty((_order(order) + 1,) + angle.shape)
        # The derivatives cycle through sin, cos, -sin, -cos.
        cycle = (sine, cosine, -sine, -cosine)
        for j in range(order + 1):
            out[j] = self.amplitude * self.omega**j * cycle[j % 4]
        out[0] += self.offset
        return out


def _polynomial_derivative(coefficients: Mapping[int, float], s: np.ndarray,
                           order: int) -> np.ndarray:
    """``d^order/ds^order`` of ``sum_k c_k s^k``."""
    out = np.zeros_like(s)
    for power, coefficient in coefficients.items():
        if power >= order:
            factor = math.factorial(power) / math.factorial(power - order)
            out = out + coefficient * factor * s ** (power - order)
    return out


class _KnotPath:
    """Rest-to-rest moves between knots ``(t_j, p_j)`` along a normalised step ``S(s)``.

    ``S`` is a polynomial with ``S(0) = 0`` and ``S(1) = 1`` (:attr:`_STEP`, power to
    coefficient) whose low derivatives vanish at both ends; equal neighbouring
    positions make a hold, and the path holds ``p_0`` before the first knot and the
    last position after the last one.
    """

    _STEP: Mapping[int, float] = {}
    # Fields of each subclass (a frozen dataclass), declared here for the type checker.
    times_s: tuple[float, ...]
    positions_rad: tuple[float, ...]

    def __post_init__(self) -> None:
        owner = type(self).__name__
        times = tuple(as_finite(f"{owner}.times_s", v) for v in self.times_s)
        positions = tuple(as_finite(f"{owner}.positions_rad", v) for v in self.positions_rad)
        if len(times) < 2:
            raise ValueError(f"{owner}.times_s has {len(times)} knot(s): give at least two")
        if len(positions) != len(times):
            raise ValueError(
                f"{owner} has {len(times)} knot times but {len(positions)} "
                "positions: give one position per knot"
            )
        if any(later <= earlier for earlier, later in itertools.pairwise(times)):
            raise ValueError(
                f"{owner}.times_s = {times!r}: knot times must be strictly increasing"
            )
        object.__setattr__(self, "times_s", times)
        object.__setattr__(self, "positions_rad", positions)

    def derivatives(self, t, order: int):
        """Return the angle and its first ``order`` derivatives, ``(order + 1,) + t.shape``.

        Parameters
        ----------
        t : array_like
            Times, s.
        order : int
            Highest derivative.

        Returns
        -------
        ndarray
            Row ``j`` the ``j``-th derivative, rad/s^j: ``Δ S^(j)(s) / T^j`` inside a
            move, zero on the holds.
        """
        t = np.asarray(t, dtype=float)
        order = _order(order)
        knots = np.asarray(self.times_s)
        positions = np.asarray(self.positions_rad)
        segment = np.clip(np.searchsorted(knots, t, side="right") - 1, 0, len(knots) - 2)
        span = knots[segment + 1] - knots[segment]
        step = positions[segment + 1] - positions[segment]
        raw = (t - knots[segment]) / span
        s = np.clip(raw, 0.0, 1.0)
        # The step is antisymmetric about the middle, S(s) = 1 - S(1 - s), so the second
        # half of a move is evaluated from its end: near either knot the polynomial is
        # then tiny and the knot position comes out exact, not a sum of the large
        # coefficients rounded (a few 1e-14 rad with the degree-9 step).
        late = s > 0.5
        u = np.where(late, 1.0 - s, s)
        # The holds before and after a move have every derivative zero; the step's
        # polynomial need not (its higher derivatives do not vanish at s = 1).
        inside = (raw > 0.0) & (raw < 1.0)
        out = np.empty((order + 1,) + t.shape)
        near = _polynomial_derivative(self._STEP, u, 0)
        out[0] = np.where(late, positions[segment + 1] - step * near,
                          positions[segment] + step * near)
        for j in range(1, order + 1):
            # d^j/ds^j of 1 - S(1 - s) is -(-1)^j S^(j)(1 - s).
            sign = np.where(late, -((-1.0) ** j), 1.0)
            value = sign * step / span**j * _polynomial_derivative(self._STEP, u, j)
            out[j] = np.where(inside, value, 0.0)
        return out

    def peak_speed(self) -> float:
        """Return the largest speed of the path, rad/s (at the middle of its fastest move)."""
        peak = float(_polynomial_derivative(self._STEP, np.array(0.5), 1))
        knots, positions = np.asarray(self.times_s), np.asarray(self.positions_rad)
        return float(np.max(peak * np.abs(np.diff(positions)) / np.diff(knots)))


@dataclasses.dataclass(frozen=True)
class MinimumJerkPath(_KnotPath):
    """Rest-to-rest minimum-jerk moves through knots, holding before and after.

    Between consecutive knots ``(t_j, p_j)`` and ``(t_{j+1}, p_{j+1})`` the angle
    follows the quintic ``p_j + (p_{j+1} - p_j) * (10 s³ - 15 s⁴ + 6 s⁵)`` with
    ``s = (t - t_j) / (t_{j+1} - t_j)``, which starts and ends with zero velocity
    and zero acceleration; equal neighbouring positions make a hold. Position,
    velocity and acceleration are therefore continuous everywhere, and on a move
    of size ``Δ`` over ``T`` seconds the peak speed is ``1.875 |Δ| / T`` and the
    peak acceleration ``(10 / sqrt(3)) |Δ| / T²``. Before the first knot the path
    holds ``p_0``, after the last it holds the last position. Its jerk jumps at the
    knots, so a reference feed-forward, which needs four derivatives, asks for
    impulses there: use :class:`SmoothMovePath` for that.

    Attributes
    ----------
    times_s : tuple of float
        Knot times, s, strictly increasing, at least two.
    positions_rad : tuple of float
        Angle at each knot, rad.
    """

    times_s: tuple[float, ...]
    positions_rad: tuple[float, ...]

    _STEP = {3: 10.0, 4: -15.0, 5: 6.0}

    def __call__(self, t):
        """Return ``(q, dq, ddq)`` at the times ``t`` (s), each of ``t``'s shape.

        Units are rad, rad/s and rad/s².
        """
        t = np.asarray(t, dtype=float)
        knots = np.asarray(self.times_s)
        positions = np.asarray(self.positions_rad)
        segment = np.clip(np.searchsorted(knots, t, side="right") - 1, 0, len(knots) - 2)
        start = knots[segment]
        span = knots[segment + 1] - start
        step = positions[segment + 1] - positions[segment]
        # Clipping s to [0, 1] turns the first and last segments into the holds
        # before and after the knots: the quintic's derivatives vanish there.
        s = np.clip((t - start) / span, 0.0, 1.0)
        s2 = s * s
        q = positions[segment] + step * s2 * s * (10.0 - 15.0 * s + 6.0 * s2)
        dq = step / span * s2 * (30.0 - 60.0 * s + 30.0 * s2)
        ddq = step / span**2 * s * (60.0 - 180.0 * s + 120.0 * s2)
        return q, dq, ddq


@dataclasses.dataclass(frozen=True)
class SmoothMovePath(_KnotPath):
    """Rest-to-rest moves through knots whose first four derivatives vanish at each knot.

    Between knots the angle follows ``p_j + Δ S(s)`` with the degree-9 step
    ``S(s) = s⁵ (126 - 420 s + 540 s² - 315 s³ + 70 s⁴)``, ``s = (t - t_j) / T``,
    the lowest-degree polynomial with ``S(0) = 0``, ``S(1) = 1`` and ``S^(j)`` zero at
    both ends for ``j = 1..4``. The path is therefore four times continuously
    differentiable (its fifth derivative jumps at the knots), which is what the
    reference feed-forward needs when it is averaged over each control period
    (:mod:`flexjoint_mj.feedforward`). Peak speed ``(630 / 256) |Δ| / T``, about
    ``2.46 |Δ| / T``, at the middle of a move.

    Attributes
    ----------
    times_s : tuple of float
        Knot times, s, strictly increasing, at least two.
    positions_rad : tuple of float
        Angle at each knot, rad.
    """

    times_s: tuple[float, ...]
    positions_rad: tuple[float, ...]

    _STEP = {5: 126.0, 6: -420.0, 7: 540.0, 8: -315.0, 9: 70.0}

    def __call__(self, t):
        """Return ``(q, dq, ddq)`` at the times ``t`` (s), each of ``t``'s shape.

        Units are rad, rad/s and rad/s².
        """
        q, dq, ddq = self.derivatives(t, 2)
        return q, dq, ddq


@dataclasses.dataclass(frozen=True)
class JointReference:
    """The reference of both joints, one path per joint.

    Attributes
    ----------
    joint1, joint2 : callable
        Paths ``path(t) -> (q, dq, ddq)`` of joint 1 and joint 2, each returning
        arrays of ``t``'s shape (rad, rad/s, rad/s²).
    """

    joint1: Callable
    joint2: Callable

    def __call__(self, t):
        """Return ``(q_ref, dq_ref, ddq_ref)`` at the times ``t`` (s), each ``t.shape + (2,)``.

        Units are rad, rad/s and rad/s².
        """
        first, second = self.joint1(t), self.joint2(t)
        return tuple(np.stack([a, b], axis=-1) for a, b in zip(first, second, strict=True))

    def derivatives(self, t, order: int) -> np.ndarray:
        """Return the reference and its first ``order`` derivatives.

        Parameters
        ----------
        t : array_like
            Times, s.
        order : int
            Highest derivative.

        Returns
        -------
        ndarray, shape ``(order + 1,) + t.shape + (2,)``
            Row ``j`` the ``j``-th derivative of both joints' angles, rad/s^j.

        Raises
        ------
        ValueError
            If a joint's path has no ``derivatives`` (a plain callable).
        """
        parts = []
        for name in ("joint1", "joint2"):
            path = getattr(self, name)
            if not callable(getattr(path, "derivatives", None)):
                raise ValueError(
                    f"the {name} path {type(path).__name__} gives no derivatives(t, order); "
                    "use a path of flexjoint_mj.scenarios (ConstantPath, SinePath, "
                    "SmoothMovePath, ...)"
                )
            parts.append(np.asarray(path.derivatives(t, order), dtype=float))
        return np.stack(parts, axis=-1)


@dataclasses.dataclass(frozen=True)
class Scenario:
    """A closed-loop experiment: reference, initial pose, duration and control rate.

    The run samples ``t_k = k * control_period_s`` for ``k = 0 .. N`` with
    ``N = duration_s / control_period_s`` (both ends included, ``N + 1``
    samples). The arm starts at ``q0``, at rest or holding its pose (``start``).

    Attributes
    ----------
    name : str
        Registry key and command-line choice.
    description : str
        One or two sentences for users, naming the paper's simulation.
    duration_s : float
        Length of the run, s; a whole number of control periods within 1e-9
        relative. Default 10 s (section 7).
    control_period_s : float
        Period over which each voltage is held, s. Default 1 ms.
    q0 : tuple of float
        Initial link angles, rad.
    reference : callable
        ``reference(t) -> (q_ref, dq_ref, ddq_ref)``, vectorised over ``t`` (s),
        each ``t.shape + (2,)`` in rad, rad/s, rad/s². Keyword only. A reference
        feed-forward also needs its ``derivatives(t, order)`` (every reference
        built from this module's paths has them).
    start : {"rest", "holding"}
        ``"rest"``: springs relaxed and no current at ``q0`` (the paper's scenarios,
        so gravity is unopposed until the rotors have wound the springs);
        ``"holding"``: the static equilibrium at ``q0`` (:data:`STARTS`). Keyword
        only, default ``"rest"``.
    """

    name: str
    description: str
    duration_s: float = 10.0  # s, section 7
    control_period_s: float = 1e-3  # s
    q0: tuple[float, float] = (0.0, 0.0)  # rad
    reference: Reference = dataclasses.field(kw_only=True)
    start: str = dataclasses.field(default="rest", kw_only=True)

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ValueError(f"Scenario.name = {self.name!r}: give a non-empty string")
        if self.start not in STARTS:
            raise ValueError(f"Scenario {self.name!r}: start = {self.start!r}; choose one of "
                             f"{', '.join(STARTS)}")
        if not callable(self.reference):
            raise ValueError(
                f"Scenario {self.name!r}: reference = {self.reference!r} is not callable; "
                "give reference(t) -> (q_ref, dq_ref, ddq_ref)"
            )
        period = as_finite(f"Scenario {self.name!r}: control_period_s", self.control_period_s)
        if not period > 0.0:
            raise ValueError(f"Scenario {self.name!r}: control_period_s = {period!r} must be > 0 s")
        duration = as_finite(f"Scenario {self.name!r}: duration_s", self.duration_s)
        if not duration > 0.0:
            raise ValueError(f"Scenario {self.name!r}: duration_s = {duration!r} must be > 0 s")
        try:
            whole_periods("duration_s", duration, period)
        except ValueError as error:
            raise ValueError(f"Scenario {self.name!r}: {error}") from None
        try:
            q0 = tuple(float(v) for v in self.q0)
        except (TypeError, ValueError):
            raise ValueError(
                f"Scenario {self.name!r}: q0 = {self.q0!r} must be two angles, rad"
            ) from None
        if len(q0) != 2 or not all(math.isfinite(v) for v in q0):
            raise ValueError(
                f"Scenario {self.name!r}: q0 = {self.q0!r} must be two finite angles, rad"
            )
        object.__setattr__(self, "duration_s", duration)
        object.__setattr__(self, "control_period_s", period)
        object.__setattr__(self, "q0", q0)
        self._check_reference_shape()

    def _check_reference_shape(self) -> None:
        probe = np.array([0.0, self.duration_s])
        result = self.reference(probe)
        if len(result) != 3 or any(np.shape(part) != (2, 2) for part in result):
            raise ValueError(
                f"Scenario {self.name!r}: reference(t) must return (q_ref, dq_ref, ddq_ref) "
                f"of shape t.shape + (2,); for t of shape (2,) it returned shapes "
                f"{[np.shape(part) for part in result]}"
            )

    @property
    def n_steps(self) -> int:
        """Number of control periods ``N`` in the run (the run has ``N + 1`` samples)."""
        return whole_periods("duration_s", self.duration_s, self.control_period_s)

    def sample_times(self) -> np.ndarray:
        """Return the sample times ``t_k = k * control_period_s``, ``k = 0 .. N``, s.

        The array has shape (N + 1,): both ends of the run are included.
        """
        return np.arange(self.n_steps + 1) * self.control_period_s

    def delay_steps(self, delay_s: float) -> int:
        """Return a feedback delay in control periods, checked against this scenario.

        Parameters
        ----------
        delay_s : float
            Transport delay, s: >= 0, a whole number of control periods within
            1e-9 relative, and shorter than the run.

        Returns
        -------
        int
            ``delay_s / control_period_s``.

        Raises
        ------
        ValueError
            If the delay is negative, not whole periods, or not shorter than the run
            (the controller would then never see a measurement after t = 0).
        """
        steps = whole_periods("delay_s", delay_s, self.control_period_s)
        if steps >= self.n_steps:
            raise ValueError(
                f"delay_s = {delay_s!r} is not shorter than the run ({self.duration_s!r} s); "
                "the controller would never see a measurement after t = 0"
            )
        return steps

    def sampled_reference(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return the sample times and the reference at each of them.

        Returns
        -------
        time_s : ndarray, shape (N + 1,)
            ``t_k = k * control_period_s``, s.
        q_ref, dq_ref : ndarray, shape (N + 1, 2)
            Reference angles (rad) and velocities (rad/s) at ``time_s``.

        Raises
        ------
        ValueError
            If the reference is not finite at every sample time.
        """
        time_s = self.sample_times()
        q_ref, dq_ref, _ = self.reference(time_s)
        rows = time_s.shape[0]
        return (time_s,
                sampled_pair(f"scenario {self.name!r}: q_ref", q_ref, rows),
                sampled_pair(f"scenario {self.name!r}: dq_ref", dq_ref, rows))

    def initial_state(self, params: PlantParams | None = None) -> np.ndarray:
        """Return the plant state at ``q0`` as :attr:`start` says, shape (10,).

        ``"rest"``: links at ``q0``, springs relaxed (rotor angles ``q0 / r``), zero
        velocities and currents (:func:`flexjoint_mj.dynamics.rest_state`).
        ``"holding"``: the static equilibrium of this plant at ``q0``
        (:func:`flexjoint_mj.dynamics.holding_state`). State order
        ``[q1, q2, qm1, qm2, dq1, dq2, dqm1, dqm2, i1, i2]``.

        Parameters
        ----------
        params : PlantParams, optional
            The plant's constants (the true plant's: the start is physical). Default
            ``PAPER_PLANT``.

        Returns
        -------
        ndarray, shape (10,)
            The initial state (rad, rad/s, A).
        """
        params = PAPER_PLANT if params is None else params
        if self.start == "holding":
            return holding_state(self.q0, params)
        return rest_state(self.q0, params)

    def reference_derivatives(self, order: int) -> np.ndarray:
        """Return the reference and its first ``order`` derivatives at the sample times.

        Returns
        -------
        ndarray, shape ``(order + 1, N + 1, 2)``
            Row ``j`` the ``j``-th derivative, rad/s^j.

        Raises
        ------
        ValueError
            If the reference gives no ``derivatives(t, order)``, or they are not
            finite.
        """
        derivatives = getattr(self.reference, "derivatives", None)
        if not callable(derivatives):
            raise ValueError(
                f"scenario {self.name!r}: its reference gives no derivatives(t, order), which "
                "the reference feed-forward needs; build it from flexjoint_mj.scenarios paths"
            )
        times = self.sample_times()
        values = np.asarray(derivatives(times, order), dtype=float)
        if values.shape != (order + 1, times.shape[0], 2) or not np.all(np.isfinite(values)):
            raise ValueError(
                f"scenario {self.name!r}: reference derivatives have shape {values.shape} "
                f"(expected {(order + 1, times.shape[0], 2)}) or are not finite"
            )
        return values


_REGISTRY: dict[str, Scenario] = {}

SCENARIOS: Mapping[str, Scenario] = types.MappingProxyType(_REGISTRY)
"""Read-only view of the registered scenarios, by name, in registration order."""


def register(scenario: Scenario) -> Scenario:
    """Add a scenario to :data:`SCENARIOS` and return it.

    Parameters
    ----------
    scenario : Scenario
        The scenario; its name must not be registered yet.

    Returns
    -------
    Scenario
        The same scenario, so that a definition can read
        ``SETPOINT = register(Scenario(...))``.

    Raises
    ------
    ValueError
        If it is not a Scenario or its name is taken.
    """
    if not isinstance(scenario, Scenario):
        raise ValueError(f"register() takes a Scenario, not {type(scenario).__name__}")
    if scenario.name in _REGISTRY:
        raise ValueError(
            f"a scenario named {scenario.name!r} is already registered; choose another name"
        )
    _REGISTRY[scenario.name] = scenario
    return scenario


def get_scenario(name: str) -> Scenario:
    """Return the registered scenario called ``name``.

    Raises
    ------
    ValueError
        If no scenario has that name; the message lists the known names.
    """
    try:
        return _REGISTRY[name]
    except (KeyError, TypeError):
        raise ValueError(
            f"unknown scenario {name!r}; known scenarios: {', '.join(scenario_names())}"
        ) from None


def scenario_names() -> tuple[str, ...]:
    """Return the names of the registered scenarios, in registration order."""
    return tuple(_REGISTRY)


def with_start(scenario: Scenario, start: str) -> Scenario:
    """Return a copy of ``scenario`` that starts as ``start`` says (:data:`STARTS`).

    Raises
    ------
    ValueError
        For an unknown start.
    """
    return dataclasses.replace(scenario, start=start)


def with_duration(scenario: Scenario, seconds: float) -> Scenario:
    """Return a copy of ``scenario`` that lasts ``seconds``.

    Parameters
    ----------
    scenario : Scenario
        The scenario to copy.
    seconds : float
        The new duration, s: finite, > 0 and a whole number of the scenario's
        control periods within 1e-9 relative.

    Returns
    -------
    Scenario
        The copy; everything but the duration is unchanged.

    Raises
    ------
    ValueError
        If the duration is not valid.
    """
    return dataclasses.replace(scenario, duration_s=seconds)


# --- The paper's scenarios -------------------------------------------------------

SETPOINT = register(Scenario(
    name="setpoint",
    description=(
        "Simulation 1: a 1 rad set point on both joints from rest at q = 0 for 10 s "
        "(the paper's value is lost; 1 rad chosen)."
    ),
    q0=(0.0, 0.0),
    # docs/paper-corrections.md, Simulation 1: the set-point value is lost; 1 rad chosen.
    reference=JointReference(ConstantPath(1.0), ConstantPath(1.0)),
))

# Simulation 2's trajectory (Fig. 7) is lost; this one stands in for it. Each
# joint makes smooth rest-to-rest moves between holds (SmoothMovePath: four
# derivatives vanish at every knot), from q = 0:
#   joint 1: hold 0 to 0.5 s; 0 -> 0.8 rad over 0.5-2.8 s; hold to 3.6 s;
#            0.8 -> 0.2 rad over 3.6-5.4 s; hold to 6.2 s; 0.2 -> 1.0 rad over
#            6.2-8.5 s; hold to 10 s.
#   joint 2: hold 0 to 1.0 s; 0 -> -0.5 rad over 1.0-2.6 s; hold to 3.8 s;
#            -0.5 -> 0.6 rad over 3.8-6.8 s; hold to 7.6 s; 0.6 -> 0.3 rad over
#            7.6-9.0 s; hold to 10 s.
# The first release used minimum-jerk moves through nearly the same knots; their jerk
# jumps at every knot, so a reference feed-forward (which needs four derivatives)
# asks for impulses there, ±200 V after averaging over a period. These moves keep
# the targets, are slightly longer so that the peak link speeds (0.86 and 0.90 rad/s)
# stay below 1 rad/s, and their feed-forward peaks at 15 V (docs/paper-corrections.md).
_TRACKING_JOINT1 = SmoothMovePath(
    times_s=(0.5, 2.8, 3.6, 5.4, 6.2, 8.5),
    positions_rad=(0.0, 0.8, 0.8, 0.2, 0.2, 1.0),
)
_TRACKING_JOINT2 = SmoothMovePath(
    times_s=(1.0, 2.6, 3.8, 6.8, 7.6, 9.0),
    positions_rad=(0.0, -0.5, -0.5, 0.6, 0.6, 0.3),
)

TRACKING = register(Scenario(
    name="tracking",
    description=(
        "Simulation 2: smooth rest-to-rest moves with holds, different on each joint "
        "(joint 1: 0 -> 0.8 -> 0.2 -> 1.0 rad, joint 2: 0 -> -0.5 -> 0.6 -> 0.3 rad), "
        "peak speed 0.9 rad/s, from rest at q = 0 for 10 s (stands in for the lost Fig. 7)."
    ),
    q0=(0.0, 0.0),
    reference=JointReference(_TRACKING_JOINT1, _TRACKING_JOINT2),
))

SINE = register(Scenario(
    name="sine",
    description=(
        "Eq. (59): θd = sin t on both joints, starting at rest at θ(0) = 1 rad with "
        "relaxed springs, for 10 s."
    ),
    q0=(1.0, 1.0),  # rad, eq. (59)
    reference=JointReference(SinePath(), SinePath()),  # eq. (59): sin t
))
