"""The simulate command: metrics, JSON, plot, video, and one-line refusals of bad input."""

import json
import os
import pathlib
import subprocess
import sys

import numpy as np
import pytest

from flexjoint_mj import simulate as simulate_cli
from flexjoint_mj.controllers import save_controller
from flexjoint_mj.fuzzy.presets import preset
from flexjoint_mj.metrics import MetricSettings
from flexjoint_mj.scenarios import get_scenario, scenario_names
from flexjoint_mj.trajectory import load as load_trajectory

ROOT = pathlib.Path(__file__).resolve().parents[1]
# A preset that converges smoothly on this plant (docs/paper-corrections.md), so runs
# are meaningful.
SMOOTH = "table3-inverse-k2"


def _run_main(argv, capsys):
    try:
        status = simulate_cli.main(argv)
    except SystemExit as exit_:  # argparse's own refusals exit from inside parse_args
        status = exit_.code
    captured = capsys.readouterr()
    return status, captured.out, captured.err


@pytest.mark.parametrize("scenario", scenario_names())
def test_mujoco_and_analytic_closed_loops_agree(scenario):
    # MRSE within 1 % between the plants (docs/model.md). Both integrate the same RK4 (MuJoCo
    # for the mechanics), so they agree far closer; the relative gap is reported.
    controller = preset(SMOOTH, "it2")
    runs = {plant: simulate_cli.simulate(controller, get_scenario(scenario), plant=plant)
            for plant in ("mujoco", "analytic")}
    mujoco_mrse = runs["mujoco"].metrics.mrse
    analytic_mrse = runs["analytic"].metrics.mrse
    gap = abs(mujoco_mrse - analytic_mrse) / analytic_mrse
    print(f"{scenario}: MRSE mujoco {mujoco_mrse:.6f} analytic {analytic_mrse:.6f} "
          f"relative gap {gap:.2e}")
    assert not runs["mujoco"].trajectory.diverged
    assert gap < 0.01


def test_json_has_the_contract_keys(tmp_path, capsys):
    out = tmp_path / "run.json"
    status, stdout, stderr = _run_main(
        ["--scenario", "setpoint", "--preset", SMOOTH, "--controller", "t1",
         "--duration", "1", "--json", str(out)], capsys)
    assert status == 0, stderr
    record = json.loads(out.read_text())
    for key in ("scenario", "controller", "plant", "mrse", "max_abs_error", "peak_voltage",
                "duration", "samples"):
        assert key in record
    assert record["scenario"] == "setpoint" and record["controller"] == "t1"
    assert record["plant"] == "mujoco"
    assert record["samples"] == 1001 and record["duration"] == pytest.approx(1.0)
    assert len(record["max_abs_error"]) == 2 and len(record["peak_voltage"]) == 2
    assert "MRSE (rad)" in stdout
    # The reversal row names its dead band (the acceptance's differs) and shows the
    # metrics' count at that band.
    row = next(line for line in stdout.splitlines() if line.startswith("voltage reversals"))
    assert row.startswith(f"voltage reversals, ±{MetricSettings().voltage_dead_band:g} V")
    counts = [float(cell) for cell in row.split("V", 1)[1].split()]
    assert counts == record["metrics"]["voltage_sign_changes"]
    # Only the JSON was asked for: nothing else is written.
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.json"]


def test_disturbance_and_delay_reach_the_loop(tmp_path, capsys):
    records = {}
    for name, extra in {"plain": [], "disturbed": ["--disturbance", "4"],
                        "delayed": ["--delay", "0.2"]}.items():
        out = tmp_path / f"{name}.json"
        status, _, stderr = _run_main(
            ["--scenario", "setpoint", "--preset", SMOOTH, "--duration", "2",
             "--plant", "analytic", "--json", str(out), *extra], capsys)
        assert status == 0, stderr
        records[name] = json.loads(out.read_text())
    # Different inputs, different runs (exact inequality: the loops see other voltages).
    assert records["disturbed"]["mrse"] != records["plain"]["mrse"]
    assert records["delayed"]["mrse"] != records["plain"]["mrse"]


def test_default_outputs_plot_and_video_under_renders(tmp_path):
    # The README's main job, shortened: no output flag -> renders/<scenario>-<controller>.*
    env = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
    completed = subprocess.run(
        [sys.executable, "-m", "flexjoint_mj.simulate", "--scenario", "tracking",
         "--preset", SMOOTH, "--duration", "1"],
        cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600,
    )
    if "no off-screen OpenGL backend" in completed.stderr:
        pytest.skip(completed.stderr.strip())
    assert completed.returncode == 0, completed.stderr
    assert "MRSE (rad)" in completed.stdout
    plot = tmp_path / "renders" / "tracking-it2.png"
    clip = tmp_path / "renders" / "tracking-it2.mp4"
    assert plot.stat().st_size > 10_000 and clip.stat().st_size > 1_000
    import imageio_ffmpeg

    reader = imageio_ffmpeg.read_frames(str(clip))
    meta = next(reader)
    frames = [np.frombuffer(f, np.uint8) for f in reader]
    assert len(frames) == 31  # 1 s at 30 fps, both ends
    assert meta["fps"] == pytest.approx(30.0)
    assert "31 frames" in completed.stdout


def test_params_file_and_saved_trajectory(tmp_path, capsys):
    params = tmp_path / "it2.json"
    save_controller(preset(SMOOTH, "it2"), params)
    saved = tmp_path / "run.npz"
    status, _, stderr = _run_main(
        ["--scenario", "sine", "--params", str(params), "--duration", "0.5",
         "--plant", "analytic", "--save", str(saved)], capsys)
    assert status == 0, stderr
    trajectory = load_trajectory(saved)
    assert trajectory.scenario == "sine" and trajectory.time_s.size == 501
    # eq. 59: the run starts at rest at 1 rad on both joints.
    np.testing.assert_array_equal(trajectory.q[0], [1.0, 1.0])


def _bad_files(tmp_path):
    malformed = tmp_path / "malformed.json"
    malformed.write_text("{not json")
    inverted = tmp_path / "inverted.json"
    data = preset(SMOOTH, "it2").to_dict()
    data["joints"][0]["mf"][1], data["joints"][0]["mf"][2] = 0.6, 0.3  # sigma_l > sigma_u
    inverted.write_text(json.dumps(data))
    return malformed, inverted


@pytest.mark.parametrize(
    "argv, fragment",
    [
        (["--scenario", "moonwalk"], "invalid choice"),
        (["--scenario", "setpoint", "--params", "{malformed}"], "not valid JSON"),
        (["--scenario", "setpoint", "--params", "{inverted}"], "sigma"),
        (["--scenario", "setpoint", "--params", "{missing}"], "cannot read"),
        (["--scenario", "setpoint", "--duration", "-1"], "--duration"),
        (["--scenario", "setpoint", "--duration", "0.0005"], "--duration"),
        (["--scenario", "setpoint", "--delay", "20"], "--delay"),
        (["--scenario", "setpoint", "--delay", "0.00025"], "--delay"),
        (["--scenario", "setpoint", "--disturbance", "nan"], "--disturbance"),
        (["--scenario", "setpoint", "--preset", "table9"], "unknown"),
        (["--scenario", "setpoint", "--preset", SMOOTH, "--params", "{malformed}"], "not both"),
        (["--scenario", "setpoint", "--preset", SMOOTH, "--plot", "{out}.jpg"], ".png"),
        (["--scenario", "setpoint", "--preset", SMOOTH, "--fps", "0"], "--fps"),
        (["--scenario", "setpoint", "--preset", SMOOTH, "--dpi", "5"], "--dpi"),
        (["--preset", SMOOTH], "--scenario"),
        (["--scenario", "setpoint", "--controller", "pd", "--feedforward", "flatness+start",
          "--plot", "{out}.png"], "no planned start"),
    ],
)
def test_bad_input_one_line_exit_2_nothing_written(argv, fragment, tmp_path, capsys,
                                                   monkeypatch):
    malformed, inverted = _bad_files(tmp_path)
    names = {"malformed": malformed, "inverted": inverted, "missing": tmp_path / "none.json",
             "out": tmp_path / "out"}
    argv = [a.format(**names) for a in argv]
    monkeypatch.chdir(tmp_path)
    before = sorted(p.name for p in tmp_path.iterdir())
    status, _, stderr = _run_main(argv, capsys)
    assert status == 2
    lines = stderr.strip().splitlines()
    assert len(lines) == 1, stderr
    assert fragment in lines[0]
    assert "Traceback" not in stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == before


def test_real_process_bad_input_exit_status():
    completed = subprocess.run(
        [sys.executable, "-m", "flexjoint_mj.simulate", "--scenario", "setpoint",
         "--duration", "-3"], capture_output=True, text=True, timeout=300, cwd=ROOT,
    )
    assert completed.returncode == 2
    assert len(completed.stderr.strip().splitlines()) == 1
    assert completed.stdout == ""


def test_both_controllers_side_by_side(tmp_path, capsys):
    out, clip = tmp_path / "both.json", tmp_path / "both.mp4"
    status, stdout, stderr = _run_main(
        ["--scenario", "setpoint", "--preset", SMOOTH, "--controller", "both",
         "--duration", "0.2", "--json", str(out), "--video", str(clip)], capsys)
    if "no off-screen OpenGL backend" in stderr:
        pytest.skip(stderr.strip())
    assert status == 0, stderr
    record = json.loads(out.read_text())
    assert record["controller"] == "both"
    assert [run["controller"] for run in record["runs"]] == ["t1", "it2"]
    import imageio_ffmpeg

    reader = imageio_ffmpeg.read_frames(str(clip))
    width, height = next(reader)["size"]
    assert (width, height) == (960, 360)  # two 480 x 360 panels
    assert sum(1 for _ in reader) == 7  # 0.2 s at 30 fps: frames at 0, 1/30, ..., 6/30


def test_still_frame_is_a_picture_at_the_asked_time(tmp_path, capsys):
    still = tmp_path / "still.png"
    status, stdout, stderr = _run_main(
        ["--scenario", "setpoint", "--preset", SMOOTH, "--duration", "0.5",
         "--plant", "analytic", "--still", str(still), "--still-time", "0.25"], capsys)
    if "no off-screen OpenGL backend" in stderr:
        pytest.skip(stderr.strip())
    assert status == 0, stderr
    import matplotlib.image

    image = matplotlib.image.imread(still)
    assert image.shape[:2] == (360, 480)
    assert image[..., :3].std() > 0.05  # a rendered scene, not a blank page
    assert "t = 0.25 s" in stdout
    assert [p.name for p in tmp_path.iterdir()] == ["still.png"]


@pytest.mark.parametrize("argv, fragment", [
    (["--still-time", "1"], "needs --still"),
    (["--still", "{out}.png", "--still-time", "3"], "--still-time"),
])
def test_bad_still_requests_refused(argv, fragment, tmp_path, capsys):
    argv = ["--scenario", "setpoint", "--preset", SMOOTH, "--duration", "1"] + [
        a.format(out=tmp_path / "s") for a in argv]
    status, _, stderr = _run_main(argv, capsys)
    assert status == 2 and fragment in stderr
    assert list(tmp_path.iterdir()) == []
