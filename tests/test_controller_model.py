"""A controller carries its own model: the parameter file's "model", what every loop gives
the feed-forward (never the simulated plant's constants), --model-params and tune's
--plant-params, the PD's gravity compensation and a plug-in kind alike.

The runs compared bit for bit go through the same loop with the same inputs (the model
given as the controller's own, or passed explicitly as ``feedforward_model``), so
exact equality is owed; the per-step loop and the twin are compared at the rounding
tolerance the other loop tests use.
"""

import json
import pathlib

import gymnasium as gym
import numpy as np
import pytest

import flexjoint_mj.gym as fg
from flexjoint_mj import simulate as simulate_command
from flexjoint_mj import tune as tune_command
from flexjoint_mj.baselines import PDController, gravity_voltage
from flexjoint_mj.closed_loop import run
from flexjoint_mj.controllers import TUNED_DIR, shipped_controller
from flexjoint_mj.kinds import (
    JointLawController,
    ParameterFileError,
    controller_from_dict,
    controller_model,
    controller_to_dict,
    kind_names,
    load_controller,
    register_kind,
    registry,
    save_controller,
    with_feedforward,
    with_model,
)
from flexjoint_mj.metrics import compute_metrics
from flexjoint_mj.params import PAPER_PLANT, plant_file_data, read_plant_file
from flexjoint_mj.plant import AnalyticPlant
from flexjoint_mj.scenarios import (
    JointReference,
    Scenario,
    SmoothMovePath,
    get_scenario,
    with_duration,
)
from flexjoint_mj.simulation import simulate
from flexjoint_mj.twin import ControllerBatch, simulate_batch

ROOT = pathlib.Path(__file__).resolve().parents[1]
PAYLOAD = ROOT / "examples" / "plant-payload.json"  # link 2 a kilogram heavier
KNOWN = ROOT / "examples" / "unknown-arm-known.json"  # link 2's centre of mass moved
PLUGIN = ROOT / "examples" / "plugin"
# The per-step loop against the twin (tests/test_twin.py, tests/test_adaptation.py): the
# same arithmetic, rounded by numpy's and numba's libm apart (near 1e-13 over a stable
# loop); smooth friction (eps = 1e-2) keeps that rounding from growing at a sticking joint.
SAME_LOOP_RTOL = 1e-9
VOLTAGE_ATOL_V = 1e-9
# The environment's compiled twin against simulate's per-step loop (tests/test_gym.py).
SAME_RUN_RAD = 1e-12
# What the controller believes in, and the plant it runs on: both off the paper's.
MODEL = read_plant_file(PAYLOAD)
PLANT = PAPER_PLANT.replace(coulomb_eps=1e-2, m=(1.1, 2.6), K=(470.0, 540.0))
MOVES = JointReference(SmoothMovePath((0.3, 1.6, 2.0, 2.9), (0.0, 0.5, 0.5, 0.1)),
                       SmoothMovePath((0.5, 1.8, 2.2, 3.0), (0.0, -0.4, -0.4, 0.2)))
SHORT_S = 1.0  # s of the tracking scenario in the command tests


def _moves(duration_s=1.0):
    return Scenario("moves", "smooth moves", duration_s=duration_s, reference=MOVES,
                    start="rest")


def _pd(mode="flatness+start+adaptive"):
    return with_feedforward(PDController.from_vector([30.0, 1.5, 30.0, 1.0]), mode)


@pytest.fixture(scope="module")
def pid():
    """The example plug-in's kind, imported from the checkout."""
    with pytest.MonkeyPatch.context() as patch:
        patch.syspath_prepend(str(PLUGIN))
        import flexjoint_pid

        yield flexjoint_pid


@pytest.fixture
def plugin_kind(pid, monkeypatch):
    """The registry with the plug-in's kind registered, as an installed entry point does."""
    kind_names()
    monkeypatch.setattr(registry, "_KINDS", dict(registry._KINDS))
    if pid.KIND.name not in registry._KINDS:
        register_kind(pid.KIND)
    return pid.KIND


# --- the parameter file ----------------------------------------------------------------

@pytest.mark.parametrize("kind", ["t1", "it2", "pd"])
def test_a_parameter_file_carries_the_model(kind, tmp_path):
    shipped = shipped_controller(kind, "tracking")
    assert controller_model(shipped) == PAPER_PLANT
    save_controller(shipped, tmp_path / "plain.json")
    assert "model" not in json.loads((tmp_path / "plain.json").read_text())
    modelled = with_model(shipped, MODEL)
    save_controller(modelled, tmp_path / "model.json")
    data = json.loads((tmp_path / "model.json").read_text())
    # The model is written as a plant file is: the payload file's own object.
    assert data["model"] == json.loads(PAYLOAD.read_text()) == plant_file_data(MODEL)
    loaded = load_controller(tmp_path / "model.json")
    assert loaded.model == MODEL and controller_model(loaded) == MODEL
    assert loaded == modelled  # every other setting as well
    assert np.array_equal(loaded.to_vector(), shipped.to_vector())
    assert controller_to_dict(loaded) == data  # and it writes back as it was read


def test_shipped_files_carry_no_model_and_mean_the_papers_plant():
    paths = sorted(TUNED_DIR.glob("**/*.json"))
    assert len(paths) >= 9  # the deployable set (3 kinds x 3 scenarios) and the paper set
    for path in paths:
        assert "model" not in json.loads(path.read_text()), path
        assert controller_model(load_controller(path)) == PAPER_PLANT, path


@pytest.mark.parametrize("model, message", [
    ({"m": [1.0, 2.0, 3.0]}, "model: m has 3 values"),
    ({"mass": 2.0}, "model: unknown plant parameter(s) mass"),
    ({"K": [500.0, -1.0]}, "model: PlantParams.K[joint 2] = -1.0: must be > 0"),
    ({"g": [9.8, 9.8]}, "model: g is one number for the plant"),
    ("heavy.json", "model: holds a JSON str"),
])
def test_a_bad_model_is_refused_in_one_line_naming_the_file(model, message, tmp_path):
    data = controller_to_dict(shipped_controller("pd", "tracking")) | {"model": model}
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(data))
    with pytest.raises(ParameterFileError) as caught:
        load_controller(path)
    text = str(caught.value)
    assert text.startswith(f"{path}: ") and message in text and "\n" not in text


def test_the_pd_gravity_compensation_believes_in_the_one_model():
    data = {"controller": "pd", "gravity_compensation": True,
            "joints": [{"kp": 0.0, "kd": 0.0}, {"kp": 0.0, "kd": 0.0}]}
    old = controller_from_dict(data)  # a file from before "model": the paper's plant
    assert old.model == PAPER_PLANT and old.options()["model"] == PAPER_PLANT
    pd = controller_from_dict(data | {"model": plant_file_data(MODEL)})
    assert pd.model == MODEL and pd.options()["model"] == MODEL
    q = np.array([0.4, -0.3])
    # Zero gains: the voltage is the compensation alone, of the carried model.
    np.testing.assert_array_equal(pd(q, np.zeros(2), q, np.zeros(2)), gravity_voltage(q, MODEL))
    assert not np.array_equal(gravity_voltage(q, MODEL), gravity_voltage(q, PAPER_PLANT))
    batch = ControllerBatch.from_controllers([pd])
    assert batch.model == MODEL and batch.options["model"] == MODEL
    np.testing.assert_array_equal(batch.law().joint_inputs(q[None], np.zeros((1, 2)))[0],
                                  gravity_voltage(q, MODEL))
    # The batch's model fills the kind's option: they cannot disagree.
    assert ControllerBatch("pd", np.zeros(4), model=MODEL).options["model"] == MODEL


# --- every loop gives the controller its own model ---------------------------------------

def test_every_loop_gives_the_controller_its_model_and_they_agree():
    scenario = _moves()
    controller = with_model(_pd(), MODEL)
    own = run(AnalyticPlant(PLANT), controller, scenario)
    explicit = run(AnalyticPlant(PLANT), _pd(), scenario, feedforward_model=MODEL)
    np.testing.assert_array_equal(own.state, explicit.state)  # the same inputs, exact
    # The PD's gravity compensation is off; the model moved the feed-forward, and the plant
    # alone does not give it: the paper's model (the default without one) differs.
    paper = run(AnalyticPlant(PLANT), _pd(), scenario)
    on_plant = run(AnalyticPlant(PLANT), _pd(), scenario, feedforward_model=PLANT)
    mrse = compute_metrics(own).mrse
    for other in (paper, on_plant):
        assert abs(compute_metrics(other).mrse / mrse - 1.0) > 0.01
    batch = ControllerBatch.from_controllers([controller])
    assert batch.model == MODEL
    for backend in ("compiled", "numpy"):
        result = simulate_batch(batch, scenario, params=PLANT, record=True, backend=backend)
        overridden = simulate_batch(ControllerBatch.from_controllers([_pd()]), scenario,
                                    params=PLANT, record=True, backend=backend,
                                    feedforward_model=MODEL)
        np.testing.assert_array_equal(result.voltage, overridden.voltage)
        assert float(result.mrse[0]) == pytest.approx(mrse, rel=SAME_LOOP_RTOL)
        np.testing.assert_allclose(result.voltage[0], own.voltage, rtol=0, atol=VOLTAGE_ATOL_V)


def test_the_gym_policy_gives_its_controller_its_model_not_the_envs_plant():
    duration_s = 1.0
    controller = with_model(shipped_controller("pd", "tracking"), MODEL)
    env = gym.make(fg.GENERIC_ID, plant="analytic", plant_params=PLANT, duration_s=duration_s)
    policy = fg.as_policy(controller, env)
    assert policy.model == MODEL
    assert fg.as_policy(shipped_controller("pd", "tracking"), env).model == PAPER_PLANT
    obs, info = env.reset(seed=0)
    states = [info["state"]]
    truncated = terminated = False
    while not (terminated or truncated):
        obs, _, terminated, truncated, info = env.step(policy(obs))
        states.append(info["state"])
    expected = simulate(controller, with_duration(get_scenario("tracking"), duration_s),
                        plant="analytic", params=PLANT)
    assert np.max(np.abs(np.array(states)[:, 0:4] - expected.trajectory.state[:, 0:4])) \
        <= SAME_RUN_RAD
    # The observation's feed-forward believes in model_params, the paper's by default.
    assert env.unwrapped.settings.model_params == PAPER_PLANT
    modelled = gym.make(fg.GENERIC_ID, plant="analytic", plant_params=PLANT,
                        model_params=str(PAYLOAD), duration_s=duration_s)
    assert modelled.unwrapped.settings.model_params == MODEL


def test_a_plugin_kind_carries_the_model_through_file_and_loops(plugin_kind, tmp_path):
    controller = JointLawController(plugin_kind, [[60.0, 5.0, 3.0, 2.0], [40.0, 5.0, 2.0, 2.0]],
                                    feedforward="flatness+start")
    modelled = with_model(controller, MODEL)
    save_controller(modelled, tmp_path / "pid.json")
    assert json.loads((tmp_path / "pid.json").read_text())["model"] == plant_file_data(MODEL)
    loaded = load_controller(tmp_path / "pid.json")
    assert loaded == modelled and loaded.model == MODEL
    scenario = _moves()
    per_step = run(AnalyticPlant(PLANT), loaded, scenario)
    explicit = run(AnalyticPlant(PLANT), controller, scenario, feedforward_model=MODEL)
    np.testing.assert_array_equal(per_step.state, explicit.state)
    result = simulate_batch(ControllerBatch.from_controllers([loaded]), scenario, params=PLANT,
                            record=True)
    assert float(result.mrse[0]) == pytest.approx(compute_metrics(per_step).mrse,
                                                  rel=SAME_LOOP_RTOL)
    np.testing.assert_allclose(result.voltage[0], per_step.voltage, rtol=0, atol=VOLTAGE_ATOL_V)
    paper = run(AnalyticPlant(PLANT), controller, scenario)
    assert not np.allclose(paper.voltage, per_step.voltage, rtol=0, atol=1e-3)


# --- the commands ---------------------------------------------------------------------

def _simulate_json(tmp_path, capsys, *flags):
    out = tmp_path / "run.json"
    status = simulate_command.main(["--scenario", "tracking", "--duration", str(SHORT_S),
                                    "--json", str(out), *flags])
    capsys.readouterr()
    assert status == 0
    return json.loads(out.read_text())


@pytest.mark.parametrize("plant", ["analytic", "mujoco"])
def test_simulate_plant_params_changes_the_plant_only(plant, tmp_path, capsys):
    """A shipped controller (flatness with the planned start and the adaptive prior) on a
    plant file keeps the paper's model; --model-params sets it."""
    controller = shipped_controller("it2", "tracking")
    assert controller.feedforward == "flatness+start+adaptive"
    scenario = with_duration(get_scenario("tracking"), SHORT_S)

    def explicit(model):
        if plant == "analytic":
            return compute_metrics(run(AnalyticPlant(MODEL), controller, scenario,
                                       feedforward_model=model)).mrse
        batch = ControllerBatch.from_controllers([controller])
        result = simulate_batch(batch, scenario, params=MODEL, plant="mujoco", threads=1,
                                record=True, feedforward_model=model)
        return compute_metrics(result.trajectory(0)).mrse  # as simulate computes it

    plant_only = _simulate_json(tmp_path, capsys, "--plant", plant, "--plant-params",
                                str(PAYLOAD))
    assert plant_only["mrse"] == explicit(PAPER_PLANT)
    assert plant_only["meta"]["model_params"] == PAPER_PLANT.to_dict()
    assert plant_only["meta"]["plant_params"] == MODEL.to_dict()
    with_model_file = _simulate_json(tmp_path, capsys, "--plant", plant, "--plant-params",
                                     str(PAYLOAD), "--model-params", str(PAYLOAD))
    assert with_model_file["mrse"] == explicit(MODEL)
    assert with_model_file["meta"]["model_params"] == MODEL.to_dict()
    assert with_model_file["model_file"] == str(PAYLOAD)
    assert with_model_file["mrse"] != plant_only["mrse"]


@pytest.mark.parametrize("command", [simulate_command, tune_command])
@pytest.mark.parametrize("content, fragment", [
    (None, "cannot read"), ("[1, 2]", "holds a JSON list"), ('{"R": -1}', "must be > 0")])
def test_a_bad_model_file_exits_2_in_one_line_and_writes_nothing(command, content, fragment,
                                                                  tmp_path, capsys):
    path = tmp_path / "model.json"
    if content is not None:
        path.write_text(content)
    out = tmp_path / "out.json"
    flags = (["--controller", "pd", "--out", str(out)] if command is tune_command
             else ["--scenario", "setpoint", "--json", str(out)])
    status = command.main([*flags, "--model-params", str(path)])
    lines = capsys.readouterr().err.strip().splitlines()
    assert status == 2 and len(lines) == 1
    assert f"--model-params {path}" in lines[0] and fragment in lines[0]
    assert not out.exists()


def _tune(tmp_path, capsys, *flags):
    out, report = tmp_path / "tuned.json", tmp_path / "tune.json"
    status = tune_command.main(["--controller", "pd", "--scenario", "setpoint", "--duration",
                                "0.3", "--particles", "4", "--iterations", "1", "--threads",
                                "1", "--out", str(out), "--json", str(report), *flags])
    capsys.readouterr()
    assert status == 0
    return json.loads(out.read_text()), json.loads(report.read_text())


def test_tune_plant_params_writes_the_model_it_tuned_for(tmp_path, capsys):
    data, report = _tune(tmp_path, capsys, "--plant-params", str(PAYLOAD))
    assert data["model"] == json.loads(PAYLOAD.read_text())
    controller = controller_from_dict(data)
    assert controller.model == MODEL
    assert report["settings"]["model_params"] == MODEL.to_dict()
    # The swarm scored the controller as written: its own model on the plant tuned for.
    scenario = with_duration(get_scenario("setpoint"), 0.3)
    result = simulate_batch(ControllerBatch.from_controllers([controller]), scenario,
                            params=MODEL)
    assert report["mrse"] == float(result.mrse[0])
    # --model-params sets the model apart from the plant; no flag: the paper's, no key.
    data, _ = _tune(tmp_path, capsys, "--plant-params", str(PAYLOAD), "--model-params",
                    str(KNOWN))
    assert data["model"] == json.loads(KNOWN.read_text())
    data, _ = _tune(tmp_path, capsys)
    assert "model" not in data
