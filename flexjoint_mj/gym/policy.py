"""Any controller of the package as a policy ``observation -> action`` of the environment.

:func:`as_policy` wraps a controller of any kind (T1, IT2, PD, a plug-in) so that run
through :class:`~flexjoint_mj.gym.FlexJointEnv` it makes the trajectory that
:func:`flexjoint_mj.simulate.simulate` makes with the same settings: each call does
what one period of :func:`flexjoint_mj.closed_loop.run` does between the measurement
and the plant (the kind's law, or its fresh per-run stepper; the reference
feed-forward of the controller's own mode, with the planned start; the adaptive
feed-forward's estimators; the integral action with its conditional integration) and
returns the voltage the loop hands the plant, less the disturbance, which the
environment adds.

The loop's integral action and adaptive estimator take the disturbance into account
(they see what the motors receive), so the policy is told it (the environment's
``disturbance`` setting) and the scenario, delay and the plant's voltage limit, most
simply by passing the environment: ``as_policy(controller, env)``. The feed-forward,
planned start and estimators believe in the controller's own model
(:func:`flexjoint_mj.kinds.files.controller_model`), as in every loop, never in the
environment's plant.

The policy keeps the state of one episode. It starts a new one by itself on an
observation of time 0 (every reset's), and :meth:`ControllerPolicy.reset` starts one
explicitly; an observation out of order (neither the next sample nor time 0) is refused.
"""

from __future__ import annotations

import math

import numpy as np

from flexjoint_mj.closed_loop import scenario_feedforward
from flexjoint_mj.feedforward import is_adaptive
from flexjoint_mj.integral import NO_INTEGRAL, check_integral_gain, has_integral, integral_step
from flexjoint_mj.kinds.files import controller_model
from flexjoint_mj.params import PAPER_PLANT, PlantParams
from flexjoint_mj.scenarios import Scenario, get_scenario
from flexjoint_mj.signals import Disturbance, disturbance_samples

__all__ = ["as_policy", "ControllerPolicy"]

# Observation columns the policy reads (flexjoint_mj.gym.settings.OBSERVATION_FIELDS).
_TIME, _Q, _QM, _DQ, _Q_REF, _DQ_REF = 0, slice(1, 3), slice(3, 5), slice(5, 7), slice(7, 9), \
    slice(9, 11)


class ControllerPolicy:
    """A controller run as the package's closed loop runs it (see :func:`as_policy`).

    Parameters
    ----------
    controller : controller
        ``controller(q_ref, dq_ref, q, dq) -> u`` of any kind.
    scenario : Scenario
        The episodes' scenario (its feed-forward and planned start).
    delay_s : float
        The environment's measurement delay, s.
    disturbance : Disturbance or None
        The environment's disturbance.
    model : PlantParams, optional
        An explicit override of the controller's model (its feed-forward's, planned
        start's and estimators'); default the controller's own.
    voltage_limit_v : float
        The plant's voltage limit, V, which clips what the motors receive (default the
        paper's 40 V).
    """

    def __init__(self, controller, scenario: Scenario, delay_s: float,
                 disturbance: Disturbance | None, model: PlantParams | None = None, *,
                 voltage_limit_v: float = PAPER_PLANT.voltage_limit) -> None:
        if not callable(controller):
            raise TypeError(f"controller is a {type(controller).__name__}: give a controller "
                            "(q_ref, dq_ref, q, dq) -> u of any kind")
        self.controller = controller
        self.scenario = scenario
        self.model = model = controller_model(controller, model)
        self.voltage_limit_v = float(voltage_limit_v)
        self.period_s = scenario.control_period_s
        self.delay_steps = scenario.delay_steps(delay_s)
        self.mode = getattr(controller, "feedforward", "none")
        feedforward = scenario_feedforward(self.mode, scenario, model)
        added = disturbance_samples(disturbance, scenario.sample_times())
        # As closed_loop.run sums them: feed-forward plus disturbance, before the loop.
        self._added = feedforward if added is None else feedforward + added
        self._disturbance = np.zeros_like(feedforward) if added is None else added
        self._has_added = added is not None or self.mode != "none"
        self.gains = np.array(check_integral_gain(getattr(controller, "integral_gain",
                                                          NO_INTEGRAL)))
        self.integrating = has_integral(self.gains)
        self.control_limit = float(getattr(controller, "voltage_limit", self.voltage_limit_v))
        self._make_stepper = getattr(controller, "stepper", None)
        self._rows = scenario.n_steps + 1
        self.reset()

    def reset(self) -> None:
        """Start a new episode: a fresh stepper, integrals and estimators."""
        stepper = self._make_stepper
        self._law = stepper(self.period_s) if callable(stepper) else self.controller
        self._integral = np.zeros(2)
        self._estimator = None
        if is_adaptive(self.mode):
            from flexjoint_mj.twin.loop_kernels import JointEstimators

            self._estimator = JointEstimators(self.model, self.period_s)
            self._received = np.zeros((self._rows, 2))
        self._next = 0

    def __call__(self, observation) -> np.ndarray:
        """Return the action (motor voltages, V) for one observation of the environment."""
        obs = np.asarray(observation, dtype=np.float64)
        if obs.ndim != 1 or obs.shape[0] < 11:
            raise ValueError(f"observation has shape {obs.shape}: give one observation of the "
                             "flexjoint_mj environment (a 1-D array)")
        k = int(round(obs[_TIME] / self.period_s))
        if k == 0:
            self.reset()
        elif k != self._next:
            raise ValueError(f"observation of sample {k} after sample {self._next - 1}: the "
                             "policy follows one episode in order (it restarts at time 0)")
        if k >= self._rows:
            raise ValueError(f"observation of sample {k}: the scenario has {self._rows - 1} steps")
        self._next = k + 1
        q_ref, dq_ref, q, dq = obs[_Q_REF], obs[_DQ_REF], obs[_Q], obs[_DQ]
        u = np.asarray(self._law(q_ref, dq_ref, q, dq), dtype=np.float64)
        added = self._added[k]
        if self._estimator is not None and k >= self.delay_steps:
            sample = k - self.delay_steps
            before = self._received[sample - 1] if sample >= 1 else np.zeros(2)
            added = added + self._estimator.correction(sample, q, obs[_QM], before)
        if self.integrating:
            u, self._integral = integral_step(u, self._integral, self.gains, q_ref - q, added,
                                              self.period_s, self.control_limit,
                                              self.voltage_limit_v)
        if not u.dot(u) < math.inf:
            raise ValueError(f"the controller returned a non-finite voltage {u.tolist()} at "
                             f"t = {obs[_TIME]:.6g} s")
        if self._estimator is not None:
            self._received[k] = np.clip(u + added, -self.voltage_limit_v, self.voltage_limit_v)
        if not self._has_added:
            return u
        # The environment adds the disturbance itself; without one, (u + added) - 0 is
        # exactly the loop's u + added.
        return (u + added) - self._disturbance[k]


def as_policy(controller, env=None, *, scenario: str | Scenario | None = None,
              delay_s: float | None = None, disturbance: float | None = None,
              model: PlantParams | None = None) -> ControllerPolicy:
    """Return ``policy(observation) -> action`` running ``controller`` as ``simulate`` does.

    Parameters
    ----------
    controller : controller
        Any kind: T1, IT2, PD, a plug-in (``shipped_controller``, ``load_controller``).
    env : FlexJointEnv, optional
        The environment the policy will run in (any wrapper of it): its scenario,
        delay, disturbance and the plant's voltage limit are taken from it.
    scenario : str or Scenario, optional
        Without ``env``: the scenario (default ``"tracking"``, the environment's default).
    delay_s : float, optional
        Without ``env``: the measurement delay, s (default 0).
    disturbance : float, optional
        Without ``env``: the pulse-train amplitude, V (default 0).
    model : PlantParams, optional
        An explicit override of the controller's model (default its own, the paper's
        plant for a controller that carries none), with or without ``env``.

    Returns
    -------
    ControllerPolicy
        Callable on one observation; ``reset()`` starts an episode (an observation of
        time 0 does too).

    Raises
    ------
    TypeError
        If ``env`` is not a flexjoint_mj environment, or it is given with settings.
    """
    if env is not None:
        if any(value is not None for value in (scenario, delay_s, disturbance)):
            raise TypeError("give either env or the settings (scenario, delay_s, "
                            "disturbance), not both")
        settings = getattr(getattr(env, "unwrapped", env), "settings", None)
        from flexjoint_mj.gym.settings import EnvSettings

        if not isinstance(settings, EnvSettings):
            raise TypeError(f"env is a {type(env).__name__}: give a flexjoint_mj environment")
        return ControllerPolicy(controller, settings.scenario, settings.delay_s,
                                settings.disturbance, model,
                                voltage_limit_v=settings.plant_params.voltage_limit)
    if scenario is None:
        scenario = "tracking"
    if isinstance(scenario, str):
        scenario = get_scenario(scenario)
    amplitude = 0.0 if disturbance is None else float(disturbance)
    return ControllerPolicy(controller, scenario, 0.0 if delay_s is None else float(delay_s),
                            Disturbance(amplitude) if amplitude != 0.0 else None, model)
