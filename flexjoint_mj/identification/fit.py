"""Output-error identification: the plant whose replay of the recorded voltages best
matches the recorded angles (and currents), with intervals that cover.

Each candidate plant is rolled out open loop on the recorded voltages from the state
the run started in (:mod:`flexjoint_mj.identification.rollout`), and the residuals
are the simulated minus the measured channels, each divided by its standard
deviation (the larger of its measurement floor and its residual RMS:
:mod:`flexjoint_mj.identification.measurement`). The candidate and every column of
its finite-difference Jacobian are one batch of the compiled twin per run. The
solver is scipy's trust-region reflective ``least_squares`` with the bounds of
:meth:`Terms.bounds <flexjoint_mj.identification.parameters.Terms.bounds>` (why this
one, docs/identification.md); the fit starts from the linear regressions of
:mod:`flexjoint_mj.identification.linear`, reweights the channels once from its
residuals and refits, and its covariance is the sandwich of
:mod:`flexjoint_mj.identification.covariance`.

Before any fit, :func:`identifiability` asks the Jacobian at the start which
constants the runs determine: a constant whose predicted 95 % half-width exceeds
:data:`IDENTIFIABLE_HALF_WIDTH` (with an allowance for coloured residuals) is one the
data cannot identify, and the directions along which the outputs do not move say
which combination they do determine.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Sequence

import numpy as np
from scipy.optimize import least_squares

from flexjoint_mj.identification.covariance import Covariance, sandwich_covariance
from flexjoint_mj.identification.linear import linear_start
from flexjoint_mj.identification.measurement import MeasurementModel
from flexjoint_mj.identification.parameters import Terms
from flexjoint_mj.identification.rollout import (
    RecordedVoltage,
    initial_state,
    recorded_scenario,
    rollout_batch,
)
from flexjoint_mj.identification.runs import RunData
from flexjoint_mj.params import PlantParams

__all__ = ["OutputError", "Identification", "Identifiability", "identifiability",
           "identify", "IDENTIFIABLE_HALF_WIDTH", "COLOUR_ALLOWANCE", "SOLVERS",
           "NotIdentifiable"]

IDENTIFIABLE_HALF_WIDTH = 0.05
"""Largest predicted relative 95 % half-width of a constant the data identify (5 %)."""

COLOUR_ALLOWANCE = 10.0
"""Factor on the white-noise standard deviation when predicting a half-width before the
fit: the sandwich covariance of the recovery benchmark came out up to a few times the
white one (docs/identification.md), so a constant passes only with room to spare."""

SOLVERS = ("scipy", "mujoco")
_FD_STEP = 1e-4  # relative step of the Jacobian's forward differences (checked 1e-6..1e-2)
_DIVERGED = 1e6  # weighted residual of a sample whose rollout diverged


class OutputError:
    """The output-error residuals of some runs, for candidate plants in batches.

    The unknowns are the fitted terms, scaled by :attr:`Terms.scale
    <flexjoint_mj.identification.parameters.Terms.scale>`, followed by four per run:
    the corrections to the run's first link and rotor angles, in encoder steps. A run
    starts at rest, but its first reading is rounded to whole counts; the slow mode of
    a link hanging against gravity (seconds) would carry that error through the whole
    replay and bias the constants, so the first state is estimated within its counts
    too.

    The currents, when every run recorded them, are compared only if an armature
    constant is fitted (:attr:`Terms.electrical
    <flexjoint_mj.identification.parameters.Terms.electrical>`): a replay's currents
    follow the model only to milliamperes and jump where a candidate changes the
    integrator's steps (:data:`~flexjoint_mj.identification.measurement.REPLAY_CURRENT_A`),
    which makes the cost rough at the scale of the mechanical constants' intervals, while
    the angles alone determine those (docs/identification.md). A recorded current still
    gives the first state.

    Parameters
    ----------
    runs : sequence of RunData
        The recorded runs.
    terms : Terms
        What is fitted, against its base plant.
    measurement : MeasurementModel
        The channels' floors.
    plant : {"twin", "mujoco"}
        What the rollouts run on.
    rotor_mount : {"base", "link"}
        Where rotor 2 sits.
    threads : int, optional
        Worker threads of the rollouts.
    """

    NUISANCE = 4  # first-state corrections per run: q1, q2, qm1, qm2

    def __init__(self, runs: Sequence[RunData], terms: Terms, measurement: MeasurementModel,
                 *, plant: str = "twin", rotor_mount: str = "base",
                 threads: int | None = None) -> None:
        self.runs = tuple(runs)
        self.terms = terms
        self.measurement = measurement
        self.plant = plant
        self.rotor_mount = rotor_mount
        self.threads = threads
        self.recorded_current = all(run.current is not None for run in self.runs)
        self.with_current = self.recorded_current and terms.electrical
        self.floors = np.array(measurement.floors(self.with_current))
        self.sigma = np.tile(self.floors, (len(self.runs), 1))
        # One encoder step of each angle channel (the floor of a quantised channel is
        # step / sqrt(12)).
        self.steps = np.sqrt(12.0) * self.floors[:4]
        self.rollouts = 0
        self._setups = []
        for run in self.runs:
            current0 = run.current[0] if self.recorded_current else None
            scenario = recorded_scenario(run.name, run.duration_s, run.period_s,
                                         run.q_measured[0], run.qm_measured[0], current0)
            self._setups.append((scenario, RecordedVoltage(run.time_s - run.time_s[0],
                                                           run.voltage)))

    @property
    def size(self) -> int:
        """Number of unknowns: the terms, then four first-state corrections per run."""
        return self.terms.size + self.NUISANCE * len(self.runs)

    @property
    def channels(self) -> tuple[str, ...]:
        """The compared channels, in the residuals' order."""
        names = ("q_measured1", "q_measured2", "qm_measured1", "qm_measured2")
        return names + (("current1", "current2") if self.with_current else ())

    def start(self, plant: PlantParams) -> np.ndarray:
        """Return the scaled unknowns of ``plant`` with no first-state corrections."""
        return np.concatenate([self.terms.values(plant) / self.terms.scale,
                               np.zeros(self.NUISANCE * len(self.runs))])

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Return the bounds of the unknowns (corrections within two steps either way)."""
        lower, upper = self.terms.bounds()
        spare = np.full(self.NUISANCE * len(self.runs), 2.0)
        return np.concatenate([lower, -spare]), np.concatenate([upper, spare])

    def measured(self, index: int) -> np.ndarray:
        """Return run ``index``'s compared channels, ``(N + 1, channels)``."""
        run = self.runs[index]
        parts = [run.q_measured, run.qm_measured]
        if self.with_current:
            parts.append(run.current)
        return np.concatenate(parts, axis=1)

    def plant_of(self, z: np.ndarray) -> PlantParams:
        """Return the plant of the scaled unknowns ``z``."""
        return self.terms.plant(z[: self.terms.size] * self.terms.scale)

    def _first_states(self, index: int, plants, z_batch: np.ndarray) -> np.ndarray:
        run = self.runs[index]
        offset = self.terms.size + self.NUISANCE * index
        current0 = run.current[0] if self.recorded_current else None
        out = []
        for plant, z in zip(plants, z_batch, strict=True):
            shift = z[offset:offset + self.NUISANCE] * self.steps
            out.append(initial_state(run.q_measured[0] + shift[0:2],
                                     run.qm_measured[0] + shift[2:4], plant, current0))
        return np.array(out)

    def errors_of_run(self, index: int, z_batch: np.ndarray) -> np.ndarray:
        """Return run ``index``'s errors simulated - measured for each row, ``(B, N+1, C)``.

        A candidate the model cannot be built for (link 1 too light to carry rotor 2 on
        the elbow) gives NaN, as a diverged rollout does.
        """
        z_batch = np.atleast_2d(z_batch)
        plants = [self.plant_of(z) for z in z_batch]
        scenario, voltage = self._setups[index]
        run = self.runs[index]
        columns = [0, 1, 2, 3] + ([8, 9] if self.with_current else [])
        out = np.full((len(plants), run.samples, len(columns)), np.nan)
        usable = [i for i, p in enumerate(plants) if _buildable(p, self.rotor_mount)]
        if usable:
            chosen = [plants[i] for i in usable]
            state = rollout_batch(chosen, scenario, voltage, plant=self.plant,
                                  rotor_mount=self.rotor_mount, threads=self.threads,
                                  first_states=self._first_states(index, chosen,
                                                                  z_batch[usable]))
            out[usable] = state[:, :, columns]
        self.rollouts += len(usable)
        return out - self.measured(index)[None]

    def errors(self, z: np.ndarray) -> list[np.ndarray]:
        """Return per run the errors at ``z``, ``(N + 1, C)``."""
        return [self.errors_of_run(i, z[None, :])[0] for i in range(len(self.runs))]

    def _weighted(self, index: int, error: np.ndarray) -> np.ndarray:
        scaled = error / self.sigma[index]
        return np.where(np.isfinite(scaled), scaled, _DIVERGED).reshape(error.shape[0], -1)

    def residual_batch(self, z_batch: np.ndarray) -> np.ndarray:
        """Return the flattened weighted residuals of each row of ``z_batch``, ``(B, M)``."""
        z_batch = np.atleast_2d(z_batch)
        return np.concatenate([self._weighted(i, self.errors_of_run(i, z_batch))
                               for i in range(len(self.runs))], axis=1)

    def jacobian(self, z: np.ndarray, base: np.ndarray | None = None
                 ) -> tuple[np.ndarray, np.ndarray]:
        """Return the weighted residuals at ``z`` and their forward-difference Jacobian.

        Each run's rollouts (the point itself unless ``base`` is given, and one per
        term and per own first-state correction) are one batch.

        Parameters
        ----------
        z : ndarray, shape (n,)
            Scaled unknowns.
        base : ndarray, shape (M,), optional
            The residuals at ``z`` if already computed (saves one rollout per run).

        Returns
        -------
        residual : ndarray, shape (M,)
        jacobian : ndarray, shape (M, n)
        """
        _, upper = self.bounds()
        steps = _FD_STEP * np.maximum(np.abs(z), 0.05)
        steps[self.terms.size:] = _FD_STEP * 10.0  # corrections are O(1) steps
        # Step inwards at an upper bound.
        steps = np.where(z + steps > upper, -steps, steps)
        blocks, columns = [], []
        for i in range(len(self.runs)):
            own = list(range(self.terms.size)) + list(
                range(self.terms.size + self.NUISANCE * i,
                      self.terms.size + self.NUISANCE * (i + 1)))
            points = z[None, :] + np.eye(z.size)[own] * steps[own, None]
            rows = points if base is not None else np.vstack([z[None, :], points])
            values = self._weighted(i, self.errors_of_run(i, rows))
            blocks.append(values)
            columns.append(own)
        sizes = [b.shape[1] for b in blocks]
        if base is None:
            base = np.concatenate([b[0] for b in blocks])
            blocks = [b[1:] for b in blocks]
        matrix = np.zeros((base.size, z.size))
        start = 0
        for block, own, size in zip(blocks, columns, sizes, strict=True):
            part = base[start:start + size]
            matrix[start:start + size, own] = ((block - part[None, :]) / steps[own, None]).T
            start += size
        return base, matrix

    def reweight(self, z: np.ndarray) -> None:
        """Set each run's channel deviations to max(floor, residual RMS) at ``z``."""
        for i, error in enumerate(self.errors(z)):
            rms = np.sqrt(np.nanmean(error**2, axis=0))
            self.sigma[i] = np.maximum(self.floors, np.where(np.isfinite(rms), rms, np.inf))

    def split(self, flat: np.ndarray) -> list[np.ndarray]:
        """Return flattened per-sample arrays ``(M, ...)`` split per run as ``(T, C, ...)``."""
        out, start = [], 0
        channels = len(self.channels)
        for run in self.runs:
            size = run.samples * channels
            out.append(flat[start:start + size].reshape(run.samples, channels,
                                                        *flat.shape[1:]))
            start += size
        return out


_ROTOR2_MASS_KG = 0.1  # the MJCF rotor's mass (models/flexjoint.xml), carried by link 1


def _buildable(plant: PlantParams, rotor_mount: str) -> bool:
    """Whether link 1 can carry rotor 2 at the elbow (see flexjoint_mj.plant.mjcf)."""
    if rotor_mount != "link":
        return True
    (m1, _), (l1, _), (lc1, _), (inertia1, _) = plant.m, plant.l, plant.lc, plant.I
    mass = m1 - _ROTOR2_MASS_KG
    if mass <= 0.0:
        return False
    com = (m1 * lc1 - _ROTOR2_MASS_KG * l1) / mass
    rest = inertia1 - mass * (com - lc1) ** 2 - _ROTOR2_MASS_KG * (l1 - lc1) ** 2
    return rest > 0.0


@dataclasses.dataclass(frozen=True)
class Identifiability:
    """What the runs can determine, from the Jacobian at the start.

    Attributes
    ----------
    labels : tuple of str
        The terms asked about.
    half_width : ndarray
        Each term's predicted relative 95 % half-width (with the colour allowance).
    identifiable : ndarray of bool
        Whether each is below :data:`IDENTIFIABLE_HALF_WIDTH`.
    weak_directions : list of dict
        Directions (in relative changes of the terms) along which the outputs hardly
        move: ``{"half_width", "terms": {label: weight}, "determined": str or None}``.
    """

    labels: tuple[str, ...]
    half_width: np.ndarray
    identifiable: np.ndarray
    weak_directions: list


def _relative_jacobian(jacobian: np.ndarray, z: np.ndarray) -> np.ndarray:
    """Jacobian in relative changes of each term (columns times the scaled value)."""
    return jacobian * np.where(z != 0.0, z, 1.0)[None, :]


def _term_information(jacobian: np.ndarray, z: np.ndarray, n_terms: int) -> np.ndarray:
    """Information on the terms' relative values, the other unknowns estimated too.

    The Schur complement ``I_tt - I_tn I_nn⁻¹ I_nt`` of the full information matrix:
    what the data say about the terms once the first-state corrections are free.
    """
    relative = np.concatenate([_relative_jacobian(jacobian[:, :n_terms], z[:n_terms]),
                               jacobian[:, n_terms:]], axis=1)
    information = relative.T @ relative
    tt = information[:n_terms, :n_terms]
    if information.shape[0] == n_terms:
        return tt
    tn = information[:n_terms, n_terms:]
    nn = information[n_terms:, n_terms:]
    return tt - tn @ np.linalg.pinv(nn) @ tn.T


def identifiability(jacobian: np.ndarray, z: np.ndarray, labels: Sequence[str],
                    values: np.ndarray) -> Identifiability:
    """Return which terms the weighted Jacobian at ``z`` determines, and what it cannot.

    Parameters
    ----------
    jacobian : ndarray, shape (M, n)
        Jacobian of the weighted residuals in the scaled unknowns; its first
        ``len(labels)`` columns are the terms, any others nuisance unknowns.
    z : ndarray, shape (n,)
        The scaled unknowns it was taken at.
    labels : sequence of str
        The terms' labels.
    values : ndarray, shape (len(labels),)
        The terms' values (their units) at ``z``.

    Returns
    -------
    Identifiability
    """
    n_terms = len(labels)
    information = _term_information(jacobian, z, n_terms)
    std = np.sqrt(np.maximum(np.diag(np.linalg.pinv(information, rcond=1e-14)), 0.0))
    half = 1.96 * COLOUR_ALLOWANCE * std
    # A term that moves nothing has no information at all.
    half = np.where(np.diag(information) > 0.0, half, np.inf)
    eigenvalues, vectors = np.linalg.eigh(information)
    weak = []
    for value, v in zip(eigenvalues, vectors.T, strict=True):
        width = np.inf if value <= 0.0 else 1.96 * COLOUR_ALLOWANCE / np.sqrt(value)
        if width <= IDENTIFIABLE_HALF_WIDTH:
            continue
        involved = {labels[j]: round(float(v[j]), 3) for j in np.argsort(-np.abs(v))
                    if abs(v[j]) > 0.15}
        weak.append({"half_width": float(width), "terms": involved,
                     "determined": _determined(v, labels, values)})
    return Identifiability(labels=tuple(labels), half_width=half,
                           identifiable=half <= IDENTIFIABLE_HALF_WIDTH,
                           weak_directions=weak)


def _determined(v: np.ndarray, labels: Sequence[str], values: np.ndarray) -> str | None:
    """The linear combination two terms along a weak direction leave determined."""
    order = np.argsort(-np.abs(v))
    a, b = order[0], order[1]
    if len(v) < 2 or np.sum(np.abs(v) > 0.02) != 2 or values[a] == 0 or values[b] == 0:
        return None
    # Along v, p_a and p_b move by v_a p_a t and v_b p_b t; c_a p_a + c_b p_b stays put.
    ratio = -v[a] * values[a] / (v[b] * values[b])
    return f"{labels[a]} + {ratio:.4g}·{labels[b]}"


@dataclasses.dataclass(frozen=True, eq=False)
class Identification:
    """The outcome of :func:`identify`.

    Attributes
    ----------
    terms : Terms
        What was fitted, against its base plant.
    start : PlantParams
        The plant the output-error fit started from (the linear regressions).
    plant : PlantParams
        The identified plant.
    estimates : ndarray, shape (n,)
        The fitted terms, their units.
    lower, upper : ndarray, shape (n,)
        The 95 % intervals, their units.
    covariance : Covariance
        Of the scaled unknowns.
    correlation : ndarray, shape (n, n)
        Correlation of the estimates.
    channels : tuple of str
        The compared channels.
    residual_rms : ndarray, shape (runs, channels)
        RMS of each run's channel residuals at the optimum, in the channel's unit.
    residuals : list of ndarray
        Per run, ``(N + 1, channels)`` residuals (simulated - measured) at the optimum.
    identifiability : Identifiability
        From the Jacobian at the start.
    cost : float
        Final ``½ Σ r²`` of the weighted residuals.
    iterations : int
        Solver iterations over both passes.
    rollouts : int
        Rollouts run.
    wall_seconds : float
        Time of the fit.
    solver : str
        ``"scipy"`` or ``"mujoco"``.
    converged : bool
        Whether the fine pass met its tolerance (rather than its evaluation limit).
    """

    terms: Terms
    start: PlantParams
    plant: PlantParams
    estimates: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    covariance: Covariance
    correlation: np.ndarray
    channels: tuple[str, ...]
    residual_rms: np.ndarray
    residuals: list
    identifiability: Identifiability
    cost: float
    iterations: int
    rollouts: int
    wall_seconds: float
    solver: str
    converged: bool = True


def _solve(problem: OutputError, z0: np.ndarray, solver: str, max_iterations: int,
           tolerance: float, callback: Callable[[dict], None] | None,
           known: tuple[np.ndarray, np.ndarray] | None = None,
           latest: list | None = None) -> tuple[np.ndarray, int, bool]:
    """Minimise the weighted residuals from ``z0``; return the optimum, the Jacobians
    evaluated and whether a tolerance was met (not the evaluation limit).

    ``known`` is the residual and Jacobian at ``z0`` if already computed; ``latest``, a
    list, receives ``[z, residual, jacobian]`` of the last Jacobian evaluated.
    """
    lower, upper = problem.bounds()
    cache = {"z": z0.copy(), "r": known[0], "J": known[1]} if known is not None else {}
    count = {"iterations": 0}
    last = latest if latest is not None else []

    def jacobian_at(z, r=None):
        if np.array_equal(cache.get("z"), z) and cache.get("J") is not None:
            r, matrix = cache["r"], cache.pop("J")
        else:
            if r is None and np.array_equal(cache.get("z"), z):
                r = cache.get("r")
            r, matrix = problem.jacobian(z, r)
        last[:] = [z.copy(), r, matrix]
        count["iterations"] += 1
        if callback is not None:
            callback({"iteration": count["iterations"], "cost": 0.5 * float(r @ r)})
        return matrix

    if solver == "mujoco":
        from mujoco import minimize

        def residual(x):
            return problem.residual_batch(np.asarray(x).T).T

        def jacobian(x, r):
            return jacobian_at(np.asarray(x, dtype=float).ravel(), np.asarray(r).ravel())

        x, trace = minimize.least_squares(z0, residual, bounds=(lower, upper),
                                          jacobian=jacobian, max_iter=max_iterations,
                                          xtol=tolerance, verbose=0)
        return np.asarray(x).ravel(), count["iterations"], len(trace) < max_iterations

    def fun(z):
        r = problem.residual_batch(z[None, :])[0]
        if not np.array_equal(cache.get("z"), z):
            cache.clear()
        cache["z"], cache["r"] = z.copy(), r
        return r

    result = least_squares(fun, z0, jac=jacobian_at, bounds=(lower, upper), method="trf",
                           x_scale="jac", max_nfev=max_iterations, xtol=tolerance,
                           ftol=tolerance, gtol=1e-12)
    # Status 0: the evaluations ran out before a tolerance was met.
    return result.x, count["iterations"], result.status > 0


def identify(runs: Sequence[RunData], terms: Terms, measurement: MeasurementModel, *,
             plant: str = "twin", rotor_mount: str = "base", solver: str = "scipy",
             threads: int | None = None, max_iterations: int = 60,
             drop_unidentifiable: bool = False,
             callback: Callable[[dict], None] | None = None) -> Identification:
    """Identify the terms from the runs; return estimates with 95 % intervals.

    Parameters
    ----------
    runs : sequence of RunData
        The recorded runs (all with currents, or the currents are not compared).
    terms : Terms
        What to fit; everything else keeps the base plant's value.
    measurement : MeasurementModel
        The channels' floors (from the sensor settings).
    plant : {"twin", "mujoco"}
        What the rollouts run on.
    rotor_mount : {"base", "link"}
        Where rotor 2 sits.
    solver : {"scipy", "mujoco"}
        scipy's ``least_squares`` (trust-region reflective) or ``mujoco.minimize``'s.
    threads : int, optional
        Worker threads of the rollouts.
    max_iterations : int
        Residual evaluations per pass at most.
    drop_unidentifiable : bool
        Drop the terms the data cannot identify (keeping their base values) and fit
        the rest, instead of refusing.
    callback : callable, optional
        Called with ``{"stage", "iteration", "cost"}`` as the fit proceeds.

    Returns
    -------
    Identification

    Raises
    ------
    NotIdentifiable
        If a term cannot be identified (and ``drop_unidentifiable`` is false), or none
        can.
    ValueError
        For an unknown solver.
    """
    if solver not in SOLVERS:
        raise ValueError(f"solver = {solver!r}: choose one of {', '.join(SOLVERS)}")
    started = time.perf_counter()

    def stage(name):
        if callback is None:
            return None
        return lambda info: callback({"stage": name, **info})

    start = linear_start(list(runs), terms)
    terms = terms.with_base(start)
    problem = OutputError(runs, terms, measurement, plant=plant, rotor_mount=rotor_mount,
                          threads=threads)
    z0 = problem.start(start)
    known = problem.jacobian(z0)
    check = identifiability(known[1], z0, terms.labels, terms.values(start))
    if not np.all(check.identifiable):
        keep = np.flatnonzero(check.identifiable)
        if not drop_unidentifiable or keep.size == 0:
            raise NotIdentifiable(problem, check)
        columns = np.concatenate([keep, np.arange(terms.size, problem.size)])
        known = (known[0], known[1][:, columns])
        terms = terms.subset(keep)
        problem = OutputError(runs, terms, measurement, plant=plant,
                              rotor_mount=rotor_mount, threads=threads)
        z0 = problem.start(start)
    # A coarse pass on the runs' first seconds (the replay's cost is its length), the
    # channels reweighted from its residuals, then the fine pass on the whole runs.
    short = [_prefix(run, COARSE_SECONDS) for run in runs]
    if all(a is b for a, b in zip(short, runs, strict=True)):
        coarse, given = problem, known
    else:
        coarse = OutputError(short, terms, measurement, plant=plant, rotor_mount=rotor_mount,
                             threads=threads)
        given = None
    z, first, _ = _solve(coarse, z0, solver, max_iterations, 1e-4, stage("fit"), given)
    problem.rollouts += coarse.rollouts if coarse is not problem else 0
    problem.reweight(z)
    latest: list = []
    z, second, converged = _solve(problem, z, solver, max_iterations, 1e-8,
                                  stage("refit"), latest=latest)
    if latest and np.array_equal(latest[0], z):
        residual, jacobian = latest[1], latest[2]
    else:
        residual, jacobian = problem.jacobian(z)
    full = sandwich_covariance(problem.split(jacobian), problem.split(residual))
    n = terms.size
    covariance = dataclasses.replace(full, matrix=full.matrix[:n, :n], white=full.white[:n, :n])
    scale = terms.scale
    estimates = z[:n] * scale
    half = covariance.t_quantile * covariance.std * scale
    errors = problem.errors(z)
    rms = np.array([np.sqrt(np.mean(e**2, axis=0)) for e in errors])
    return Identification(
        terms=terms, start=start, plant=problem.plant_of(z), estimates=estimates,
        lower=estimates - half, upper=estimates + half, covariance=covariance,
        correlation=covariance.correlation(), channels=problem.channels, residual_rms=rms,
        residuals=errors, identifiability=check, cost=0.5 * float(residual @ residual),
        iterations=first + second, rollouts=problem.rollouts,
        wall_seconds=time.perf_counter() - started, solver=solver, converged=converged)


COARSE_SECONDS = 10.0  # s of each run the coarse pass fits


def _prefix(run: RunData, seconds: float) -> RunData:
    """The first ``seconds`` of a run (the run itself if it is no longer)."""
    rows = int(round(seconds / run.period_s)) + 1
    if rows >= run.samples:
        return run
    cut = slice(0, rows)
    return dataclasses.replace(
        run, time_s=run.time_s[cut], voltage=run.voltage[cut], q_measured=run.q_measured[cut],
        qm_measured=run.qm_measured[cut],
        current=None if run.current is None else run.current[cut])


class NotIdentifiable(ValueError):
    """The runs cannot identify a constant asked for; the message says which and why."""

    def __init__(self, problem: OutputError, check: Identifiability) -> None:
        bad = [f"{label} (±{width:.2g} relative)" for label, width, ok in
               zip(check.labels, check.half_width, check.identifiable, strict=True) if not ok]
        runs = ", ".join(run.name for run in problem.runs)
        channels = ", ".join(problem.channels)
        hint = ""
        for weak in check.weak_directions:
            if weak["determined"]:
                hint = f"; they determine {weak['determined']}"
                break
        missing = ("" if problem.with_current else " (no current channel)"
                   if not problem.recorded_current else
                   " (currents not compared: no armature constant fitted)")
        super().__init__(f"runs {runs}: channels {channels}{missing} cannot identify "
                         f"{', '.join(bad) or 'any constant'}{hint}; leave it out of --fit")
        self.check = check
