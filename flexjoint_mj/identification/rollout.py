"""Open-loop rollouts of recorded voltages on the compiled twin (or MuJoCo), in batches.

A recorded run is replayed on a candidate plant by driving it with the voltages the
run applied, period by period, from the state the run started in. The batched closed
loop of :func:`flexjoint_mj.twin.simulate_batch` does that when its controller gives
nothing (a PD of zero gains) and the recorded voltages enter where a disturbance
enters, before the plant's limit: the same compiled integrator as every other loop,
many candidate plants (a Jacobian's columns) in one call, one thread per run.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np

from flexjoint_mj.params import PlantParams
from flexjoint_mj.scenarios import ConstantPath, JointReference, Scenario

__all__ = ["RecordedVoltage", "RecordedScenario", "initial_state", "recorded_scenario",
           "rollout_batch"]


@dataclasses.dataclass(frozen=True, eq=False)
class RecordedVoltage:
    """A voltage sequence held over each period, in the form a loop's disturbance takes.

    Attributes
    ----------
    time_s : ndarray, shape (N + 1,)
        Sample times of the run, s.
    voltage_v : ndarray, shape (N + 1, 2)
        The voltage applied over each period, V.
    """

    time_s: np.ndarray
    voltage_v: np.ndarray

    def voltage(self, t):
        """Return the recorded voltage at the sample times ``t`` (s), ``t.shape + (2,)``, V."""
        t = np.asarray(t, dtype=float)
        period = self.time_s[1] - self.time_s[0]
        index = np.clip(np.rint((t - self.time_s[0]) / period).astype(int), 0,
                        self.time_s.shape[0] - 1)
        return self.voltage_v[index]

    def to_dict(self) -> dict:
        """Return a JSON-ready description (for records)."""
        return {"recorded_voltage": True, "samples": int(self.time_s.shape[0])}


def initial_state(q0_rad, qm0_rad, params: PlantParams, current0_a=None) -> np.ndarray:
    """Return the state a run starts in: at rest at the measured angles.

    The speeds are zero; the currents are the measured ones when there are any, else
    the ones that hold each rotor still against its spring at that winding,
    ``r K (r qm - q) / Km`` (zero for relaxed springs), for ``params``.

    Parameters
    ----------
    q0_rad, qm0_rad : array_like, shape (2,)
        Link and rotor angles at the first sample, rad.
    params : PlantParams
        The candidate plant.
    current0_a : array_like, shape (2,), optional
        Measured armature currents at the first sample, A.

    Returns
    -------
    ndarray, shape (10,)
        ``[q1, q2, qm1, qm2, dq1, dq2, dqm1, dqm2, i1, i2]``.
    """
    q0 = np.asarray(q0_rad, dtype=float)
    qm0 = np.asarray(qm0_rad, dtype=float)
    r, stiffness, km = (np.asarray(getattr(params, name)) for name in ("r", "K", "Km"))
    if current0_a is None:
        current = r * stiffness * (r * qm0 - q0) / km
    else:
        current = np.asarray(current0_a, dtype=float)
    return np.concatenate([q0, qm0, np.zeros(4), current])


@dataclasses.dataclass(frozen=True, eq=False)
class RecordedScenario(Scenario):
    """A scenario that starts where a recorded run started (see :func:`initial_state`).

    Attributes
    ----------
    q0_measured : tuple of float
        Link angles at the first sample, rad.
    qm0_measured : tuple of float
        Rotor angles at the first sample, rad.
    current0 : tuple of float or None
        Measured currents at the first sample, A, or None.
    states : dict
        First states by ``id`` of a plant object of the batch (see
        :func:`rollout_batch`); empty: every run starts from the measured angles.
    """

    q0_measured: tuple[float, float] = dataclasses.field(default=(0.0, 0.0), kw_only=True)
    qm0_measured: tuple[float, float] = dataclasses.field(default=(0.0, 0.0), kw_only=True)
    current0: tuple[float, float] | None = dataclasses.field(default=None, kw_only=True)

    states: dict = dataclasses.field(default_factory=dict, kw_only=True, repr=False)

    def initial_state(self, params: PlantParams | None = None) -> np.ndarray:
        """Return the recorded run's first state for the candidate plant ``params``.

        A state given for this very plant object in :attr:`states` (a batch whose runs
        start from different estimates of the first state) takes precedence.
        """
        if params is None:
            raise ValueError("a recorded scenario needs the candidate plant's constants")
        given = self.states.get(id(params))
        if given is not None:
            return given
        return initial_state(self.q0_measured, self.qm0_measured, params, self.current0)


def recorded_scenario(name: str, duration_s: float, period_s: float, q0, qm0,
                      current0=None) -> RecordedScenario:
    """Return the scenario of a recorded run: its length, rate and first state.

    Parameters
    ----------
    name : str
        A label (the run's file name).
    duration_s, period_s : float
        Length and sample period of the run, s.
    q0, qm0 : array_like, shape (2,)
        First measured link and rotor angles, rad.
    current0 : array_like, shape (2,), optional
        First measured currents, A.

    Returns
    -------
    RecordedScenario
    """
    q0 = tuple(float(v) for v in q0)
    return RecordedScenario(
        name=name, description=f"replay of the recorded run {name}", duration_s=duration_s,
        control_period_s=period_s, q0=q0,
        reference=JointReference(ConstantPath(q0[0]), ConstantPath(q0[1])),
        q0_measured=q0, qm0_measured=tuple(float(v) for v in qm0),
        current0=None if current0 is None else tuple(float(v) for v in current0))


def rollout_batch(plants: Sequence[PlantParams], scenario: RecordedScenario,
                  voltage: RecordedVoltage, *, plant: str = "twin", rotor_mount: str = "base",
                  threads: int | None = None, first_states: np.ndarray | None = None
                  ) -> np.ndarray:
    """Return the states of the recorded voltages replayed on each plant, in one batch.

    Parameters
    ----------
    plants : sequence of PlantParams
        The candidate plants (B of them).
    scenario : RecordedScenario
        Length, rate and first state of the run.
    voltage : RecordedVoltage
        The voltages the run applied.
    plant : {"twin", "mujoco"}
        The compiled reduced model or MuJoCo's mechanics.
    rotor_mount : {"base", "link"}
        Where rotor 2 sits (``"link"`` on MuJoCo only).
    threads : int, optional
        Worker threads (default all).
    first_states : ndarray, shape (B, 10), optional
        Each rollout's first state (default the scenario's for each plant). The plants
        are then copied, so that equal constants with different first states stay
        different runs of the batch.

    Returns
    -------
    ndarray, shape (B, N + 1, 10)
        The states; NaN after a rollout that diverged.
    """
    from flexjoint_mj.twin import ControllerBatch, simulate_batch

    if first_states is not None:
        plants = [dataclasses.replace(p) for p in plants]
        scenario = dataclasses.replace(scenario, states={
            id(p): np.asarray(x, dtype=float) for p, x in zip(plants, first_states,
                                                              strict=True)})

    zero = ControllerBatch("pd", np.zeros((len(plants), 4)))
    result = simulate_batch(zero, scenario, disturbance=voltage, params=list(plants),
                            record=True, threads=threads, plant=plant,
                            rotor_mount=rotor_mount)
    return np.asarray(result.state)
