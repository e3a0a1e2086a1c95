"""The per-step closed loop: a plant, a controller and a scenario make a trajectory.

:func:`run` drives any plant with the package's plant interface
(``reset(x0) -> state``, ``step(u) -> state``, ``control_period``) with any
controller ``controller(q_ref, dq_ref, q, dq) -> u`` through one scenario, with
the paper's optional disturbance (Simulation 4) and transport delay
(Simulation 5), and returns a :class:`~flexjoint_mj.trajectory.Trajectory`.

Timing: samples sit at ``t_k = k * Tc`` for ``k = 0 .. N``. At each step
``k = 0 .. N-1`` the controller receives the reference at ``t_k`` and the
measurement ``(q, dq)`` of ``t_{k-n}`` (``n`` the delay in control periods, the
initial measurement while ``k < n``); its voltage plus the reference feed-forward
and the disturbance at ``t_k`` is held by the plant over ``[t_k, t_{k+1})``. Both
are added to the controller's (already ±40 V limited) voltage, and the plant's own
±40 V limit then applies to the sum: ``u_plant = clip(u_ctrl + u_ff + d, ±40)``; the
motor never sees more than its limit (section 7). The feed-forward is that of a
controller whose ``feedforward`` is ``"flatness"`` (:mod:`flexjoint_mj.feedforward`),
computed once from the scenario's reference and the controller's own model
(:func:`flexjoint_mj.kinds.files.controller_model`: a parameter file's ``"model"``, the
paper's plant without one), never from the simulated plant's constants.

The loop itself is kept lean, since a 10 s run is 10,000 Python-level steps:
the reference and disturbance are evaluated for every sample before it starts,
the records are preallocated, and the fuzzy inputs (when the controller offers
``scaled_inputs``) are computed afterwards in one vectorised call.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from flexjoint_mj.feedforward import is_adaptive
from flexjoint_mj.integral import NO_INTEGRAL, check_integral_gain, has_integral, integral_step
from flexjoint_mj.kinds.files import controller_model
from flexjoint_mj.observer import observer_run
from flexjoint_mj.params import PAPER_PLANT, PlantParams
from flexjoint_mj.protocols import Controller, Plant
from flexjoint_mj.scenarios import Scenario
from flexjoint_mj.sensors import IDEAL, SensorReader, SensorSettings
from flexjoint_mj.signals import DelayLine, Disturbance, disturbance_samples
from flexjoint_mj.trajectory import Trajectory

__all__ = ["run", "scenario_feedforward", "fuzzy_inputs", "DIVERGENCE_NORM"]

DIVERGENCE_NORM = 1e6
"""A state whose Euclidean norm exceeds this (mixed units: rad, rad/s, A) has diverged.

A physically bounded run stays far below it: the ±40 V limit caps rotor speeds
near 150 rad/s and currents at 25 A, so even a link spinning for the whole of a
long run keeps the norm in the thousands, while a numerically unstable
integration overflows within a few steps.
"""

_MEASURED_COLUMNS = [0, 1, 4, 5]  # q1, q2, dq1, dq2 in the state order


def scenario_feedforward(mode: str, scenario: Scenario, model: PlantParams) -> np.ndarray:
    """Return the feed-forward voltages of a run, ``(N + 1, 2)`` V (zeros for ``"none"``).

    Parameters
    ----------
    mode : str
        The controller's feed-forward (:data:`flexjoint_mj.feedforward.FEEDFORWARD_MODES`);
        an adaptive mode's voltages are those it starts from, before any correction.
    scenario : Scenario
        Reference, sample times and (for the planned start) the initial state.
    model : PlantParams
        The model the feed-forward believes in (the nominal plant); the planned start
        starts from the scenario's initial state as this model has it.

    Returns
    -------
    ndarray, shape (N + 1, 2)
        :func:`flexjoint_mj.feedforward.feedforward_voltages` of the reference, or
        :func:`flexjoint_mj.start_plan.planned_feedforward_voltages`; read only: they
        depend on the scenario and the model alone, so the last few are kept and a
        tuning's thousands of batches on one scenario compute them once.

    Raises
    ------
    ValueError
        On an unknown mode, a reference without derivatives, or a start too far from
        the reference for a planned start within the voltage budget.
    """
    from flexjoint_mj.feedforward import planned_voltages_mode

    mode = planned_voltages_mode(mode)
    if mode == "none":
        return np.zeros((scenario.n_steps + 1, 2))
    try:
        hash((scenario, model))
    except TypeError:  # a scenario with an unhashable reference of a user's: no memo
        return _flatness_voltages.__wrapped__(mode, scenario, model)
    return _flatness_voltages(mode, scenario, model)


@functools.lru_cache(maxsize=16)
def _flatness_voltages(mode: str, scenario: Scenario, model: PlantParams) -> np.ndarray:
    from flexjoint_mj.feedforward import feedforward_voltages
    from flexjoint_mj.scenarios import with_duration
    from flexjoint_mj.start_plan import PLAN_LONGEST_S, planned_feedforward_voltages

    period = scenario.control_period_s
    if mode == "flatness+start":
        # Planned on at least the longest plan's samples: a run shorter than its plan
        # gets the plan's first periods, since the plan does not depend on the run's length.
        rows = scenario.n_steps + 1
        longest = math.ceil(PLAN_LONGEST_S / period - 1e-9) * period
        longer = scenario if scenario.duration_s >= longest else with_duration(scenario,
                                                                               longest)
        voltages = planned_feedforward_voltages(longer.reference_derivatives(4),
                                                longer.initial_state(model), period, model)
        if longer is not scenario:
            voltages = voltages[:rows].copy()
            voltages[-1] = voltages[-2]  # the last row repeats, as every voltage record
    else:
        voltages = feedforward_voltages(scenario.reference_derivatives(4), period, model)
    voltages.setflags(write=False)
    return voltages


def _resolve_params(plant, params) -> PlantParams:
    if params is not None:
        return params
    own = getattr(plant, "params", None)
    return own if isinstance(own, PlantParams) else PAPER_PLANT


def _check_period(plant, scenario) -> None:
    period = getattr(plant, "control_period", None)
    if period is None:
        raise ValueError(
            f"{type(plant).__name__} has no control_period attribute; the closed loop "
            "needs a plant that holds each voltage for one control period"
        )
    if not math.isclose(float(period), scenario.control_period_s, rel_tol=1e-9, abs_tol=0.0):
        raise ValueError(
            f"the plant's control_period ({period!r} s) differs from scenario "
            f"{scenario.name!r}'s control_period_s ({scenario.control_period_s!r} s); "
            "build the plant with the scenario's control period"
        )


def _observed_law(law, observer, k: int, y: np.ndarray, limit: float) -> np.ndarray:
    """The law on the observed error from the planned state, with the observer's feedback
    joined within the controller's limit (``y``: what the controller sees at ``t_k``)."""
    u_observer, observed = observer.feedback_voltage(k, y[None, 0:4])
    plan = observer.planned[k]
    u = law(plan[0:2], plan[4:6], observed[0, 0:2], observed[0, 2:4])
    return np.clip(u + u_observer[0], -limit, limit)


def run(plant: Plant, controller: Controller, scenario: Scenario, *,
        disturbance: Disturbance | None = None, delay_s: float = 0.0,
        params: PlantParams | None = None,
        feedforward_model: PlantParams | None = None,
        sensors: SensorSettings | None = None) -> Trajectory:
    """Run one closed loop through a scenario and return its trajectory.

    Parameters
    ----------
    plant : plant
        An object with ``reset(x0) -> state``, ``step(u) -> state`` (which limits
        ``u`` to ±voltage_limit and holds it for one control period) and
        ``control_period`` (s), equal to the scenario's. It is reset to the
        scenario's initial state.
    controller : callable
        ``controller(q_ref, dq_ref, q, dq) -> u`` with arrays of shape (2,) in rad
        and rad/s, returning two voltages (V) already limited to ±voltage_limit.
        If it has ``scaled_inputs(q_ref, dq_ref, q, dq) -> x`` of shape
        ``(..., 2, 2)``, the fuzzy inputs are recorded (computed after the run). If it
        has ``stepper(control_period_s)``, the run calls the fresh per-run controller
        that returns instead (a kind whose law keeps state, an integrator say). If it
        has a nonzero ``integral_gain`` (two gains, V/(rad·s)), the loop adds integral
        action on the error after it (:mod:`flexjoint_mj.integral`), within its
        ``voltage_limit``.
    scenario : Scenario
        Reference, initial angles, duration and control period.
    disturbance : Disturbance, optional
        A voltage added to the controller's on both motors (anything with
        ``voltage(t) -> (..., 2)`` in V); the plant's limit then applies to the sum.
    delay_s : float
        Transport delay of the measurement, s (>= 0, a whole number of control
        periods, shorter than the run). Default 0.
    params : PlantParams, optional
        Constants for the initial state and for the recorded applied voltage
        (``voltage_limit``). Default: the plant's ``params`` attribute if it has one,
        else ``PAPER_PLANT``.
    feedforward_model : PlantParams, optional
        An explicit override of the model the controller's reference feed-forward,
        planned start and adaptive prior believe in; default the controller's own
        (:func:`flexjoint_mj.kinds.files.controller_model`), never ``params``: the
        error is in the plant, not in what the controller believes.
    sensors : SensorSettings, optional
        What the controller measures (:mod:`flexjoint_mj.sensors`): quantised angles,
        an estimated speed, noise, read before the delay line. Default ideal, the exact
        state.

    Returns
    -------
    Trajectory
        The ``N + 1`` samples of the run. If the state turns non-finite or its norm
        exceeds :data:`DIVERGENCE_NORM`, or the controller returns a non-finite
        voltage, the run stops there: ``diverged`` is True, ``meta["stop_reason"]``
        says why and when, and every later row is NaN.

    Raises
    ------
    ValueError
        If the control periods differ, the delay is invalid or not shorter than
        the run, or the reference, disturbance or initial state is malformed.
    """
    _check_period(plant, scenario)
    period = scenario.control_period_s
    steps = scenario.n_steps
    delay_steps = scenario.delay_steps(delay_s)
    params = _resolve_params(plant, params)
    model = controller_model(controller, feedforward_model)
    rows = steps + 1

    time_s, q_ref, dq_ref = scenario.sampled_reference()
    added = disturbance_samples(disturbance, time_s)
    mode = getattr(controller, "feedforward", "none")
    u_ff = scenario_feedforward(mode, scenario, model)
    # Observer-based feedback (flexjoint_mj.observer), when the controller asks for it.
    observer = observer_run(controller, scenario, model, u_ff)
    if added is not None:
        u_ff = u_ff + added

    x = np.array(plant.reset(scenario.initial_state(params)), dtype=float)
    if x.shape != (10,) or not np.all(np.isfinite(x)):
        raise ValueError(
            f"{type(plant).__name__}.reset returned a state of shape {x.shape}; "
            "expected 10 finite values in the package's state order"
        )
    state = np.full((rows, 10), np.nan)
    seen = np.full((rows, 10), np.nan)
    u_ctrl = np.full((rows, 2), np.nan)
    state[0] = x
    sensors = IDEAL if sensors is None else sensors
    reader = None if sensors.ideal else SensorReader(sensors, period, rows)
    sensed = np.full((rows, 10), np.nan)  # what the sensors read; unused when ideal
    if reader is not None:
        sensed[0] = reader.read(0, x)
    # The whole (measured) state goes through the delay line; the controller reads q and
    # dq from it.
    line = DelayLine(delay_s, period, x if reader is None else sensed[0])
    make_stepper = getattr(controller, "stepper", None)
    law = make_stepper(period) if callable(make_stepper) else controller
    push, step = line.push, plant.step
    q_rows, dq_rows = list(q_ref), list(dq_ref)
    # Feed-forward and disturbance together; a zero row adds exactly nothing.
    added_rows = list(u_ff) if (added is not None or mode != "none") else None
    limit_sq = DIVERGENCE_NORM * DIVERGENCE_NORM
    stop_reason, stop_time = None, None
    # Integral action after the law (flexjoint_mj.integral); none: the loop as before.
    gains = np.array(check_integral_gain(getattr(controller, "integral_gain", NO_INTEGRAL)))
    integrating = has_integral(gains)
    integral, zero_row = np.zeros(2), np.zeros(2)
    control_limit = float(getattr(controller, "voltage_limit", params.voltage_limit))
    # Adaptive feed-forward (flexjoint_mj.adaptation): the estimator takes each measurement
    # the controller sees with the voltage the motors received over the period before it,
    # in the twin kernel's own compiled arithmetic.
    estimator = None
    if is_adaptive(mode):
        from flexjoint_mj.twin.loop_kernels import JointEstimators

        estimator = JointEstimators(model, period)
    correction = np.zeros((rows, 2))
    received = np.zeros((rows, 2))

    for k in range(steps):
        y = push(x if reader is None else sensed[k])
        seen[k] = y
        u = (law(q_rows[k], dq_rows[k], y[0:2], y[4:6]) if observer is None else
             _observed_law(law, observer, k, y, control_limit))
        u_ctrl[k] = u
        added_k = added_rows[k] if added_rows is not None else zero_row
        if estimator is not None and k >= delay_steps:
            sample = k - delay_steps
            correction[k] = estimator.correction(
                sample, y[0:2], y[2:4], received[sample - 1] if sample >= 1 else zero_row)
            added_k = added_k + correction[k]
        if integrating:
            u_ctrl[k], integral = integral_step(
                u_ctrl[k], integral, gains, q_rows[k] - y[0:2], added_k, period,
                control_limit, params.voltage_limit)
        u = u_ctrl[k]
        # NaN fails every comparison, so one test catches NaN and infinities.
        if not u.dot(u) < math.inf:
            stop_reason = (f"controller returned a non-finite voltage {u.tolist()} "
                           f"at t = {time_s[k]:.6g} s")
            stop_time = float(time_s[k])
            break
        if estimator is not None:
            received[k] = np.clip(u + added_k, -params.voltage_limit, params.voltage_limit)
        if observer is not None:
            observer.commanded_voltage(k, (u + observer.feedforward[k] + correction[k])[None])
        try:
            x = step(u + added_k if added_rows is not None else u)
        except FloatingPointError as error:
            # The plant found its state non-finite (a failed integration): the run
            # diverged there, as the test below would have said.
            stop_reason = f"state diverged at t = {time_s[k + 1]:.6g} s ({error})"
            stop_time = float(time_s[k + 1])
            break
        if not x.dot(x) < limit_sq:
            stop_reason = (
                f"state diverged at t = {time_s[k + 1]:.6g} s (norm {math.sqrt(x.dot(x)):.3g} "
                f"exceeds {DIVERGENCE_NORM:g} or is not finite)"
            )
            stop_time = float(time_s[k + 1])
            break
        state[k + 1] = x
        if reader is not None:
            sensed[k + 1] = reader.read(k + 1, x)
    else:
        seen[steps] = push(x if reader is None else sensed[steps])
        u_ctrl[steps] = u_ctrl[steps - 1]
        correction[steps] = correction[steps - 1]  # the last voltage repeats whole

    applied = (u_ctrl if added_rows is None else
               u_ctrl + u_ff if estimator is None else u_ctrl + (u_ff + correction))
    voltage = np.clip(applied, -params.voltage_limit, params.voltage_limit)
    # Held periods in which the plant's limit clipped controller + feed-forward + disturbance.
    clipped_periods = int(np.count_nonzero(np.any(voltage[:steps] != applied[:steps], axis=-1)
                                           & ~np.isnan(applied[:steps, 0])))
    measured = seen[:, _MEASURED_COLUMNS]
    inputs = fuzzy_inputs(controller, q_ref, dq_ref, measured)

    meta = {
        "scenario_description": scenario.description,
        "duration_s": scenario.duration_s,
        "control_period_s": period,
        "samples": rows,
        "delay_s": float(delay_s),
        "delay_steps": delay_steps,
        "disturbance": (disturbance.to_dict()  # type: ignore[union-attr]
                        if hasattr(disturbance, "to_dict") else None),
        "feedforward": mode,
        "integral_gain": gains.tolist(),
        # The adaptive feed-forward's final estimate of each motor's (a, b, c).
        "motor_estimates": None if estimator is None else estimator.estimate.tolist(),
        "sensors": sensors.to_dict(),
        "start": scenario.start,
        "clipped_periods": clipped_periods,
        "voltage_limit": params.voltage_limit,
        "plant": type(plant).__name__,
        # A function's own name says more than "function"; an instance has no __qualname__.
        "controller": getattr(controller, "__qualname__", type(controller).__name__),
        "stop_reason": stop_reason,
        "stop_time_s": stop_time,
    }
    return Trajectory(
        time_s=time_s, q_ref=q_ref, dq_ref=dq_ref, state=state, measured=measured,
        voltage=voltage, controller_voltage=u_ctrl, fuzzy_inputs=inputs,
        scenario=scenario.name, meta=meta, diverged=stop_reason is not None,
        sensed=None if reader is None else sensed[:, [0, 1, 2, 3, 4, 5]],
    )


def fuzzy_inputs(controller, q_ref, dq_ref, measured) -> np.ndarray | None:
    """Return the scaled fuzzy inputs the controller saw, ``(N + 1, 2, 2)``, or None.

    Parameters
    ----------
    controller : controller
        A controller; only one with ``scaled_inputs(q_ref, dq_ref, q, dq)`` has inputs.
    q_ref, dq_ref : ndarray, shape (N + 1, 2)
        The reference, rad and rad/s.
    measured : ndarray, shape (N + 1, 4)
        What the controller measured ``(q1, q2, dq1, dq2)``; NaN rows after a stop.

    Returns
    -------
    ndarray or None
        NaN in the rows the controller did not see.
    """
    scaled_inputs = getattr(controller, "scaled_inputs", None)
    if scaled_inputs is None:
        return None
    # Rows of a run that stopped early stay NaN; only the rows the controller saw count.
    valid = int(np.count_nonzero(~np.isnan(measured[:, 0])))
    inputs = np.full((q_ref.shape[0], 2, 2), np.nan)
    values = np.asarray(
        scaled_inputs(q_ref[:valid], dq_ref[:valid], measured[:valid, 0:2], measured[:valid, 2:4]),
        dtype=float,
    )
    if values.shape != (valid, 2, 2):
        raise ValueError(
            f"{type(controller).__name__}.scaled_inputs returned shape {values.shape}; "
            f"expected ({valid}, 2, 2) for {valid} samples"
        )
    inputs[:valid] = values
    return inputs
