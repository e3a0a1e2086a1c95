"""Tuning on the twin: the swarm lowers the cost, the CLI writes loadable files, refuses bad
input in one line, and survives Ctrl-C with a checkpoint that resumes."""

import json
import os
import pathlib
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from flexjoint_mj.baselines import PDController
from flexjoint_mj.fuzzy import FuzzyController
from flexjoint_mj.kinds import get_kind, load_controller
from flexjoint_mj.objectives import DEPLOYABLE_VARIATION_WEIGHT
from flexjoint_mj.scenarios import get_scenario, with_duration
from flexjoint_mj.search_space import search_space
from flexjoint_mj.tune import main
from flexjoint_mj.tuning import build_controller, make_objective, tune_controller
from flexjoint_mj.twin import ControllerBatch, simulate_batch

ROOT = pathlib.Path(__file__).resolve().parents[1]
SHORT = ["--duration", "1", "--particles", "6", "--iterations", "4"]
# The PD runs with gravity compensation, so the kind's option is exercised too.
OPTIONS = {"t1": {}, "it2": {}, "pd": {"gravity_compensation": True}}
# What the swarm's twin evaluates: the exact reducer in place of KM (same numbers).
TWIN_OPTIONS = {"t1": {}, "it2": {"type_reduction": "exact"}, "pd": OPTIONS["pd"]}


@pytest.mark.parametrize("kind", ["t1", "it2", "pd"])
def test_a_small_swarm_lowers_the_cost(kind):
    scenario = with_duration(get_scenario("setpoint"), 1.0)
    records = []
    outcome = tune_controller(kind, scenario, particles=8, iterations=6, seed=1,
                              options=OPTIONS[kind], callback=records.append)
    history = outcome.pso.history
    assert len(history) == 6 and outcome.pso.evaluations == 48
    assert np.all(np.diff(history) <= 0.0), "the best cost never rises"
    assert history[-1] < history[0]
    # The best point decodes to the returned controller, whose twin MRSE is the cost.
    assert np.array_equal(outcome.vector, outcome.space.decode(outcome.point))
    assert np.array_equal(outcome.controller.to_vector(), outcome.vector)
    again = simulate_batch(ControllerBatch(kind, outcome.vector, **TWIN_OPTIONS[kind]),
                           scenario)
    assert float(again.mrse) == outcome.pso.fun
    assert [r.iteration for r in records] == list(range(1, 7))


def test_same_seed_same_tuning_bit_for_bit():
    scenario = with_duration(get_scenario("sine"), 0.5)
    first = tune_controller("it2", scenario, particles=5, iterations=3, seed=4)
    second = tune_controller("it2", scenario, particles=5, iterations=3, seed=4, threads=1)
    assert np.array_equal(first.point, second.point)
    assert np.array_equal(first.pso.history, second.pso.history)
    other = tune_controller("it2", scenario, particles=5, iterations=3, seed=5)
    assert not np.array_equal(first.point, other.point)


@pytest.mark.parametrize("kind", ["t1", "it2", "pd"])
def test_bounded_runs_move_the_swarm_exactly_as_full_runs(kind):
    """Capping each particle's run at its personal best changes nothing the swarm sees."""
    scenario = with_duration(get_scenario("setpoint"), 1.0)
    settings = dict(particles=10, iterations=6, seed=7, options=OPTIONS[kind])
    seen = {True: [], False: []}
    results = {bounded: tune_controller(kind, scenario, bounded=bounded,
                                        callback=lambda r, b=bounded: seen[b].append(r),
                                        **settings)
               for bounded in (True, False)}
    assert np.array_equal(results[True].point, results[False].point)
    assert np.array_equal(results[True].pso.history, results[False].pso.history)
    assert [r.best_cost for r in seen[True]] == [r.best_cost for r in seen[False]]
    # The caps did act: some iteration's costs were lower bounds of cut runs.
    assert any(b.mean_cost < f.mean_cost for b, f in zip(seen[True], seen[False], strict=True))


def test_objective_is_the_twin_mrse_of_the_decoded_points():
    scenario = with_duration(get_scenario("setpoint"), 0.5)
    space = search_space("t1")
    points = np.random.default_rng(0).uniform(size=(3, 30))
    costs = make_objective(space, scenario)(points)
    direct = simulate_batch(ControllerBatch("t1", space.decode(points)), scenario).mrse
    assert np.array_equal(costs, direct)


@pytest.mark.parametrize("asked, used", [("km", "exact"), ("ekm", "exact"), ("eiasc", "exact"),
                                         ("exact", "exact"), ("nie-tan", "nie-tan")])
def test_the_swarm_evaluates_interval_reducers_exactly(asked, used):
    assert get_kind("it2").fast_options(type_reduction=asked)["type_reduction"] == used


def test_build_controller_kinds():
    assert isinstance(build_controller("pd", [1.0, 0.1, 2.0, 0.2]), PDController)
    it2 = build_controller("it2", search_space("it2").decode(np.full(42, 0.5)),
                           type_reduction="exact")
    assert isinstance(it2, FuzzyController) and it2.type_reduction == "exact"


def test_cli_writes_loadable_parameters_json_and_plot(tmp_path, capsys):
    out, report, plot = tmp_path / "best.json", tmp_path / "run.json", tmp_path / "conv.png"
    status = main(["--controller", "it2", *SHORT, "--seed", "3", "--out", str(out),
                   "--json", str(report), "--plot", str(plot)])
    captured = capsys.readouterr()
    assert status == 0
    assert captured.err == "", "no progress bar and no warning off a terminal"
    assert "on MujocoPlant" in captured.out and "deployable objective" in captured.out
    controller = load_controller(out)
    data = json.loads(report.read_text())
    assert np.allclose(controller.to_vector(), data["best_vector"], rtol=0, atol=0)
    assert data["evaluations"] == 24 and len(data["history"]) == 4
    assert data["best_cost"] == min(data["history"]) == data["history"][-1]
    assert data["seed"] == 3 and data["settings"]["particles"] == 6
    assert data["wall_seconds"] > 0.0
    check = data["mujoco_check"]
    # The twin and MuJoCo run the same model and integrator: the 1 % bound of docs/controllers.md.
    assert check["mrse_mujoco"] == pytest.approx(check["mrse_twin"], rel=1e-2)
    # The deployable cost adds the weighted voltage variation to the MRSE, worst over
    # the plant and its nudge; the nominal MRSE of the best is reported beside it.
    assert check["mrse_twin"] == data["mrse"] <= data["best_cost"]
    assert data["terms"]["scenarios"]["setpoint"]["plants"]["nominal"]["mrse"] == data["mrse"]
    assert controller.feedforward == "flatness"
    png = plot.read_bytes()
    assert png.startswith(b"\x89PNG") and len(png) > 5000


def test_cli_tunes_a_gravity_compensated_pd(tmp_path, capsys):
    out = tmp_path / "pd.json"
    assert main(["--controller", "pd", "--gravity-compensation", *SHORT, "--out", str(out)]) == 0
    data = json.loads(out.read_text())
    assert data["controller"] == "pd" and data["gravity_compensation"] is True
    assert load_controller(out).gravity_compensation  # any kind loads through one loader


@pytest.mark.parametrize("argv", [
    [],
    ["--controller", "t3"],
    ["--controller", "t1", "--particles", "0"],
    ["--controller", "t1", "--iterations", "-2"],
    ["--controller", "t1", "--seed", "-1"],
    ["--controller", "t1", "--particles", "many"],
    ["--controller", "t1", "--scenario", "moon"],
    ["--controller", "t1", "--duration", "0"],
    ["--controller", "t1", "--duration", "1.0005"],
    ["--controller", "t1", "--delay", "20"],
    ["--controller", "t1", "--delay", "0.00025"],
    ["--controller", "t1", "--disturbance", "inf"],
    ["--controller", "t1", "--threads", "0"],
    ["--controller", "t1", "--type-reduction", "exact"],
    ["--controller", "it2", "--gravity-compensation"],
    ["--controller", "it2", "--out", "OUT.txt"],
    ["--controller", "it2", "--plot", "OUT.jpg"],
    ["--controller", "it2", "--json", "OUT.json", "--out", "OUT.json"],
    ["--controller", "pd", "--variation-weight", "-0.01"],
    ["--controller", "pd", "--variation-weight", "nan"],
    ["--controller", "pd", "--variation-weight", "0.03", "--objective", "paper"],
    ["--controller", "pd", "--integral-gain", "1,-2"],
    ["--controller", "pd", "--integral-gain", "5"],
    ["--controller", "pd", "--integral-gain", "nan,1"],
    ["--controller", "pd", "--integral-gain", "a,b"],
    # a 1 rad step at t = 0: too far from rest for a planned start within 36 V
    ["--controller", "pd", "--feedforward", "flatness+start", "--scenario", "setpoint"],
])
def test_bad_arguments_give_one_line_and_status_2(argv, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    try:
        status = main(argv)
    except SystemExit as exit:  # argparse's own errors leave through parser.exit
        status = exit.code
    assert status == 2
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("python -m flexjoint_mj.tune: error:")
    assert captured.out == ""
    assert list(tmp_path.iterdir()) == [], "no output file after bad input"


def test_a_checkpoint_of_other_settings_is_refused(tmp_path, capsys):
    checkpoint = tmp_path / "swarm.npz"
    assert main(["--controller", "t1", *SHORT, "--checkpoint", str(checkpoint)]) == 0
    capsys.readouterr()
    before = checkpoint.read_bytes()
    status = main(["--controller", "t1", *SHORT, "--scenario", "sine",
                   "--checkpoint", str(checkpoint)])
    err = capsys.readouterr().err.strip().splitlines()
    assert status == 2 and len(err) == 1 and "scenario 'setpoint' there, 'sine' now" in err[0]
    assert checkpoint.read_bytes() == before


def test_the_variation_weight_is_the_costs_and_the_records(tmp_path, capsys):
    reports = {}
    for weight in (None, "0.02", "0.05"):
        report = tmp_path / f"{weight}.json"
        extra = [] if weight is None else ["--variation-weight", weight]
        assert main(["--controller", "pd", *SHORT, "--json", str(report), *extra]) == 0
        reports[weight] = json.loads(report.read_text())
    capsys.readouterr()
    # The default is the objective's own weight, recorded as the number it is.
    assert reports[None]["settings"]["variation_weight"] == DEPLOYABLE_VARIATION_WEIGHT == 0.02
    assert reports[None]["best_cost"] == reports["0.02"]["best_cost"]
    # Each run's cost is its MRSE plus w times both motors' total variation over the
    # N + 1 = 1001 samples of the 1 s run (1e-12: the two sums' rounding), and the best
    # cost is the worst of the plant and its nudge, as the terms recompute it.
    for weight, data in reports.items():
        w = float(weight or DEPLOYABLE_VARIATION_WEIGHT)
        assert data["settings"]["variation_weight"] == w
        runs = data["terms"]["scenarios"]["setpoint"]["plants"]
        for run in runs.values():
            assert run["cost"] == pytest.approx(
                run["mrse"] + w * sum(run["total_variation"]) / 1001, rel=1e-12)
        assert data["best_cost"] == pytest.approx(max(r["cost"] for r in runs.values()),
                                                  rel=1e-12)
        assert sum(runs["nominal"]["total_variation"]) > 0.0  # so w is tested at all


def test_a_checkpoint_keeps_its_variation_weight(tmp_path, capsys):
    checkpoint = tmp_path / "swarm.npz"
    assert main(["--controller", "pd", *SHORT, "--checkpoint", str(checkpoint)]) == 0
    # The default weight spelled out is the same swarm: it resumes.
    assert main(["--controller", "pd", *SHORT, "--checkpoint", str(checkpoint),
                 "--variation-weight", "0.02"]) == 0
    capsys.readouterr()
    status = main(["--controller", "pd", *SHORT, "--checkpoint", str(checkpoint),
                   "--variation-weight", "0.03"])
    err = capsys.readouterr().err.strip().splitlines()
    assert status == 2 and len(err) == 1 and "variation_weight" in err[0]


def test_an_integral_gain_is_held_in_the_swarm_and_carried_by_its_result(tmp_path, capsys):
    # The swarm tunes the kind's vector with the integral fixed: its best cost is what the
    # written controller, integral included, gives; the file and the settings record it.
    out, report = tmp_path / "pd.json", tmp_path / "report.json"
    argv = ["--controller", "pd", *SHORT, "--scenario", "tracking", "--out", str(out),
            "--json", str(report)]
    assert main([*argv, "--integral-gain", "100,30"]) == 0
    assert "integral gain 100, 30 V/(rad·s)" in capsys.readouterr().out
    data = json.loads(report.read_text())
    assert data["settings"]["integral_gain"] == [100.0, 30.0]
    controller = load_controller(out)
    assert controller.integral_gain == (100.0, 30.0)
    from flexjoint_mj.objectives import deployable_objective
    from flexjoint_mj.tuning import objective_terms

    scenario = with_duration(get_scenario("tracking"), 1.0)
    terms = objective_terms(controller, scenario, objective=deployable_objective())
    assert terms["cost"] == pytest.approx(data["best_cost"], rel=1e-12)
    # without the integral the same vector costs something else: the swarm ran with it
    plain = objective_terms(PDController.from_vector(controller.to_vector(),
                                                     feedforward=controller.feedforward),
                            scenario, objective=deployable_objective())
    assert plain["cost"] != pytest.approx(data["best_cost"], rel=1e-9)
    # a checkpoint keeps its integral gain
    checkpoint = tmp_path / "swarm.npz"
    assert main([*argv, "--integral-gain", "100,30", "--checkpoint", str(checkpoint)]) == 0
    capsys.readouterr()
    status = main([*argv, "--checkpoint", str(checkpoint)])
    err = capsys.readouterr().err.strip().splitlines()
    assert status == 2 and len(err) == 1 and "integral_gain" in err[0]


def test_ctrl_c_keeps_a_checkpoint_that_resumes_to_the_uninterrupted_result(tmp_path):
    checkpoint = tmp_path / "swarm.npz"
    argv = ["--controller", "t1", "--duration", "0.5", "--particles", "4", "--objective",
            "paper", "--iterations", "400", "--seed", "2", "--checkpoint", str(checkpoint)]
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    process = subprocess.Popen([sys.executable, "-m", "flexjoint_mj.tune", *argv],
                               cwd=tmp_path, env=env, stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60.0
    while not checkpoint.exists() and time.monotonic() < deadline and process.poll() is None:
        time.sleep(0.05)
    process.send_signal(signal.SIGINT)
    out, err = process.communicate(timeout=60)
    assert process.returncode == 130, (out, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "run the same command again to resume" in lines[0]
    with np.load(checkpoint) as data:
        stopped_at = json.loads(str(data["header"]))["iteration"]
    assert 1 <= stopped_at < 400
    # Resume to a short end instead of 400 (a checkpoint may be resumed with more
    # iterations than it holds), and compare with an uninterrupted run to that end.
    end = stopped_at + 3
    report = tmp_path / "resumed.json"
    resumed_argv = [a if a != "400" else str(end) for a in argv] + ["--json", str(report)]
    assert main(resumed_argv) == 0
    resumed = json.loads(report.read_text())
    assert resumed["resumed"] is True
    straight = tune_controller("t1", with_duration(get_scenario("setpoint"), 0.5),
                               particles=4, iterations=end, seed=2)
    assert resumed["history"] == straight.pso.history.tolist()
    assert resumed["best_vector"] == straight.vector.tolist()
