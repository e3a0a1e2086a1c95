"""How low the plant draws' median goes for a controller within every other tracking target.

    python scripts/draws_frontier.py [--kinds pd t1] [--search scales|full] [--draws 40]
        [--width W] [--draw-seed 7] [--generations 25] [--popsize 12] [--seed 1]
        [--unconstrained]

A constrained search (scipy's differential evolution) for the lowest median MRSE over
``--draws`` plants with ±20 % error on every constant but the geometry (drawn with
``--draw-seed``, not the acceptance figures' seed), on the tracking scenario and the
twin, with the flatness feed-forward and its planned start from the nominal model, among
controllers that meet the nominal tracking targets at the same time:

* ``pd``: its four gains and both integral gains, each on a log scale;
* a fuzzy kind, ``--search scales`` (default): the shipped tracking tuning's rule base
  and membership functions held, its six scale gains (each times 1/4 to 4) and both
  integral gains (3 to 1000 V/(rad·s)); ``--search full``: every coordinate of the
  kind's swarm box and both integral gains, started from the shipped tuning, the box
  narrowed to ``±--width`` about it in the swarm's unit coordinates (default 1: all
  of it).

The nominal figures searched under, each within its target less a 5 % margin (the
acceptance also measures on MuJoCo and at a 0.1 ms step, which move the shipped
tunings' figures by up to about 1.5 %; a point at the edge of the targets can move
more, and the final measurement says so): MRSE, max |e| after 0.5 s and no
saturation then, reversals and total variation per motor; max |e| over the whole run
from a holding start; MRSE, reversals and total variation through the realistic
sensors. A violation costs ``0.05 rad`` per unit of relative excess, which no median
gain repays. ``--unconstrained`` drops them: the lowest median the structure reaches
at all.

The feed-forward is the fixed one, ``flatness+start``, whatever the shipped file's:
this is the frontier of controllers whose feed-forward keeps the nominal model, which
the adaptive feed-forward (:mod:`flexjoint_mj.adaptation`) was made to pass.

``--popsize`` is scipy's: points per coordinate. The best point is then measured as
the acceptance measures the shipped tunings
(:func:`flexjoint_mj.acceptance.tracking_figures`: MuJoCo, the 200 acceptance draws,
the realistic sensors) and printed beside the targets. 14-21 minutes per kind on a
2-core machine at the defaults; it prints, it asserts nothing
(docs/deployable-control.md quotes its figures).
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time

import numpy as np
from scipy.optimize import differential_evolution

from flexjoint_mj import uncertainty
from flexjoint_mj.acceptance import (
    REVERSAL_BAND_V,
    SENSOR_TARGETS,
    SETTLE_S,
    TRACKING_TARGETS,
    tracking_figures,
)
from flexjoint_mj.controllers import shipped_controller
from flexjoint_mj.kinds import get_kind
from flexjoint_mj.kinds.files import with_integral
from flexjoint_mj.params import PAPER_PLANT
from flexjoint_mj.scenarios import get_scenario, with_start
from flexjoint_mj.sensors import REALISTIC
from flexjoint_mj.twin import ControllerBatch, simulate_batch

MARGIN = 0.05
"""Share of each target kept free for the acceptance's MuJoCo and fine-step figures."""

PENALTY_RAD = 0.05
"""Cost of a violation per unit of relative excess over its limit, rad."""

PD_BOX = {  # V/rad, V·s/rad and V/(rad·s): each spans a decade or more about the shipped gain
    "kp1": (20.0, 600.0), "kd1": (1.0, 12.0), "kp2": (30.0, 600.0), "kd2": (0.2, 6.0),
    "ki1": (3.0, 2000.0), "ki2": (3.0, 2000.0)}
SCALE_RANGE = (0.25, 4.0)
INTEGRAL_RANGE = (3.0, 1000.0)
SCALE_SUFFIXES = (".k1", ".k2", ".k0")


def limits() -> dict[str, float]:
    """Every nominal figure's limit, the target less the margin (counts: the target)."""
    t, s = TRACKING_TARGETS, SENSOR_TARGETS
    keep = 1.0 - MARGIN
    return {"mrse": keep * t["mrse_rad"], "after": keep * t["max_error_after_settle_rad"],
            "saturated": 0.5, "reversals": t["reversals_per_motor"],
            "variation": keep * t["total_variation_v_per_motor"],
            "holding": keep * t["max_error_after_settle_rad"],
            "sensed_mrse": keep * s["mrse_rad"], "sensed_reversals": s["reversals_per_motor"],
            "sensed_variation": keep * s["total_variation_v_per_motor"]}


class Search:
    """A kind's search coordinates, their decoding and the figures of a population."""

    def __init__(self, kind: str, search: str, draws: int, draw_seed: int,
                 width: float = 1.0) -> None:
        self.kind = kind
        self.tracking = get_scenario("tracking")
        self.holding = with_start(self.tracking, "holding")
        _, plants = uncertainty.draw_plants(draws, 0.2, draw_seed, PAPER_PLANT,
                                            uncertainty.ALL_BUT_GEOMETRY)
        self.plants = list(plants)
        spec = get_kind(kind)
        base = ControllerBatch.from_controllers([shipped_controller(kind, "tracking")])
        self.options = dict(base.options)  # the shipped tuning's (reducer, rule base, ...)
        if kind == "pd":
            self.lower = np.log10([low for low, _ in PD_BOX.values()])
            self.upper = np.log10([high for _, high in PD_BOX.values()])
            self.start = np.log10(np.r_[base.vectors[0], base.integral_gains[0]])
            self.decode = self._decode_pd
            return
        self.base = np.array(base.vectors[0])
        integral = np.log10(np.clip(base.integral_gains[0], *INTEGRAL_RANGE))
        low_i, high_i = np.log10(INTEGRAL_RANGE)
        if search == "scales":
            self.scales = [i for i, name in enumerate(spec.names)
                           if name.endswith(SCALE_SUFFIXES)]
            n = len(self.scales)
            self.lower = np.r_[np.full(n, np.log10(SCALE_RANGE[0])), low_i, low_i]
            self.upper = np.r_[np.full(n, np.log10(SCALE_RANGE[1])), high_i, high_i]
            self.start = np.r_[np.zeros(n), integral]
            self.decode = self._decode_scales
        else:
            self.space = spec.search_space()
            centre = np.clip(self.space.encode(self.base[None])[0], 0.0, 1.0)
            self.lower = np.r_[np.clip(centre - width, 0.0, 1.0), low_i, low_i]
            self.upper = np.r_[np.clip(centre + width, 0.0, 1.0), high_i, high_i]
            self.start = np.r_[centre, integral]
            self.decode = self._decode_full

    def _decode_pd(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        values = 10.0 ** x
        return values[:, :4], values[:, 4:]

    def _decode_scales(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        n = len(self.scales)
        vectors = np.repeat(self.base[None], len(x), axis=0)
        vectors[:, self.scales] *= 10.0 ** x[:, :n]
        return vectors, 10.0 ** x[:, n:]

    def _decode_full(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        n = self.space.dims
        return self.space.decode(x[:, :n]), 10.0 ** x[:, n:]

    def batch(self, vectors: np.ndarray, gains: np.ndarray) -> ControllerBatch:
        return ControllerBatch(self.kind, vectors, feedforward="flatness+start",
                               integral_gain=gains, **self.options)

    def figures(self, x: np.ndarray) -> dict[str, np.ndarray]:
        """Every searched figure of the population ``x`` (rows), on the twin."""
        vectors, gains = self.decode(x)
        batch = self.batch(vectors, gains)
        common = dict(feedforward_model=PAPER_PLANT, reversal_band_v=REVERSAL_BAND_V)
        nominal = simulate_batch(batch, self.tracking, record=True, **common)
        after = nominal.time_s >= SETTLE_S
        held = np.abs(nominal.voltage[:, :-1]) >= PAPER_PLANT.voltage_limit
        out = {"mrse": np.asarray(nominal.mrse),
               "after": np.max(np.abs(nominal.error[:, after]), axis=(1, 2)),
               "saturated": np.count_nonzero(np.any(held, axis=2) & after[:-1], axis=1),
               "reversals": np.max(nominal.reversals, axis=1),
               "variation": np.max(nominal.total_variation, axis=1),
               "failed": np.asarray(nominal.failed)}
        del nominal, held
        holding = simulate_batch(batch, self.holding, record=True, **common)
        out["holding"] = np.max(np.abs(holding.error), axis=(1, 2))
        del holding
        sensed = simulate_batch(batch, self.tracking, sensors=REALISTIC, **common)
        out.update(sensed_mrse=np.asarray(sensed.mrse),
                   sensed_reversals=np.max(sensed.reversals, axis=1),
                   sensed_variation=np.max(sensed.total_variation, axis=1))
        count, each = len(x), len(self.plants)
        drawn = self.batch(np.repeat(vectors, each, axis=0), np.repeat(gains, each, axis=0))
        result = simulate_batch(drawn, self.tracking, params=self.plants * count, **common)
        out["median"] = np.median(np.asarray(result.mrse).reshape(count, each), axis=1)
        return out


def cost(figures: dict[str, np.ndarray], bounds: dict[str, float]) -> np.ndarray:
    """The median plus the penalty on every figure past its limit; failed runs cost 1 rad."""
    excess = np.zeros(len(figures["median"]))
    for name, limit in bounds.items():
        excess += np.maximum(np.asarray(figures[name], dtype=float) / limit - 1.0, 0.0)
    value = figures["median"] + PENALTY_RAD * excess
    value[figures["failed"] | ~np.isfinite(value)] = 1.0
    return value


def search(kind: str, args: argparse.Namespace) -> None:
    space = Search(kind, args.search, args.draws, args.draw_seed, args.width)
    bounds = {} if args.unconstrained else limits()
    best: dict = {}
    started = time.perf_counter()

    def objective(columns: np.ndarray) -> np.ndarray:
        x = columns.T
        figures = space.figures(x)
        values = cost(figures, bounds)
        i = int(np.argmin(values))
        if not best or values[i] < best["cost"]:
            best.update(cost=float(values[i]), x=x[i].copy(),
                        figures={name: float(v[i]) for name, v in figures.items()})
        return values

    def report(_xk, convergence) -> None:
        report.generation += 1
        f = best["figures"]
        print(f"  generation {report.generation:3d} ({time.perf_counter() - started:5.0f} s): "
              f"cost {best['cost']:.4e}, median {f['median']:.3e}, MRSE {f['mrse']:.2e}, "
              f"after 0.5 s {f['after']:.2e}, holding {f['holding']:.2e}, "
              f"{f['variation']:.0f} V, {f['sensed_variation']:.0f} V through the sensors",
              flush=True)
    report.generation = 0

    label = "pd gains" if kind == "pd" else f"{kind} {args.search}"
    print(f"{label}: {len(space.start)} coordinates, {args.draws} draws of seed "
          f"{args.draw_seed}, {'no constraints' if args.unconstrained else 'within the targets'}",
          flush=True)
    box = list(zip(space.lower, space.upper, strict=True))
    differential_evolution(objective, box, vectorized=True, updating="deferred",
                           popsize=args.popsize, maxiter=args.generations,
                           seed=args.seed, callback=report, polish=False, tol=1e-4,
                           x0=space.start)
    vectors, gains = space.decode(best["x"][None])
    spec = get_kind(kind)
    controller = dataclasses.replace(
        with_integral(spec.from_vector(vectors[0], **space.options),
                      [float(g) for g in gains[0]]),
        feedforward="flatness+start")
    print(f"  best vector {np.round(vectors[0], 6).tolist()}")
    print(f"  integral gains {np.round(gains[0], 3).tolist()} V/(rad·s)")
    figures = tracking_figures(controller, draws=200, sensors=REALISTIC)
    m, sensed = figures["mujoco"], figures["through_sensors"]
    worst_unseen = max(r["mrse_rad"] for r in figures["references"].values())
    t, s = TRACKING_TARGETS, SENSOR_TARGETS
    rows = [("MRSE on MuJoCo", m["mrse_rad"], t["mrse_rad"]),
            ("  at 0.1 ms", figures["fine_step"]["mrse_rad"], t["mrse_rad"]),
            ("max |e| after 0.5 s", m["max_error_after_settle_rad"],
             t["max_error_after_settle_rad"]),
            ("  at 0.1 ms", figures["fine_step"]["max_error_after_settle_rad"],
             t["max_error_after_settle_rad"]),
            ("max |e|, holding start", figures["holding"]["max_error_rad"],
             t["max_error_after_settle_rad"]),
            ("reversals per motor", max(m["reversals_per_motor"]), t["reversals_per_motor"]),
            ("total variation per motor (V)", max(m["total_variation_v_per_motor"]),
             t["total_variation_v_per_motor"]),
            ("periods at the limit after 0.5 s", m["saturated_periods_after_settle"], 0),
            ("|MuJoCo / twin - 1|", figures["mujoco_twin_gap"], t["mujoco_twin_gap"]),
            ("nudge spread", figures["nudge_spread"], t["nudge_spread"]),
            ("median of the 200 acceptance draws", figures["draws_median_mrse_rad"],
             t["draws_median_mrse_rad"]),
            ("worst unseen reference", worst_unseen, t["unseen_mrse_rad"]),
            ("sensors: MRSE", sensed["mrse_rad"], s["mrse_rad"]),
            ("sensors: reversals per motor", max(sensed["reversals_per_motor"]),
             s["reversals_per_motor"]),
            ("sensors: total variation (V)", max(sensed["total_variation_v_per_motor"]),
             s["total_variation_v_per_motor"])]
    for name, value, target in rows:
        verdict = "ok" if value <= target else "MISSED"
        print(f"    {name:<36} {value:<12.4g} {target:<10g} {verdict}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--kinds", nargs="+", default=["pd", "t1"],
                        choices=["t1", "it2", "pd"])
    parser.add_argument("--search", choices=["scales", "full"], default="scales")
    parser.add_argument("--width", type=float, default=1.0)
    parser.add_argument("--draws", type=int, default=40)
    parser.add_argument("--draw-seed", type=int, default=7)
    parser.add_argument("--generations", type=int, default=25)
    parser.add_argument("--popsize", type=int, default=12)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--unconstrained", action="store_true")
    args = parser.parse_args(argv)
    if args.draws < 1 or args.generations < 1 or args.popsize < 1:
        print("draws_frontier: --draws, --generations and --popsize must be >= 1",
              file=sys.stderr)
        return 2
    if not 0.0 < args.width <= 1.0:
        print(f"draws_frontier: --width {args.width}: must be in (0, 1]", file=sys.stderr)
        return 2
    for kind in args.kinds:
        search(kind, args)
    return 0


if __name__ == "__main__":
    sys.exit(main())
