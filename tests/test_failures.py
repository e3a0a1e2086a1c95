"""Every failure path keeps the commands' promise, tried as a hostile user would.

Bad outputs, oversized runs, damaged checkpoints and a bad MUJOCO_GL are refused
before any work, with one line on stderr and exit status 2; a command that fails or
is stopped by a signal leaves none of its outputs and no temporary file; a tuning
stopped by SIGTERM resumes to exactly the uninterrupted result. Each test asserts
the exit status, the single stderr line and the files present afterwards.
"""

from __future__ import annotations

import errno
import json
import os
import pathlib
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from flexjoint_mj import simulate as simulate_cli
from flexjoint_mj import tune as tune_cli
from flexjoint_mj.controllers import save_controller, tuned_path
from flexjoint_mj.fuzzy.presets import preset
from flexjoint_mj.reproduce import cli as reproduce_cli
from flexjoint_mj.simulate import DEFAULT_TUNING

ROOT = pathlib.Path(__file__).resolve().parents[1]
SMOOTH = "table3-inverse-k2"  # a preset that converges (docs/paper-corrections.md)
SIMULATE = ["--scenario", "setpoint", "--preset", SMOOTH, "--duration", "0.1",
            "--plant", "analytic"]
TUNE = ["--controller", "t1", "--duration", "0.1", "--particles", "4", "--iterations", "2"]
COMMANDS = {"simulate": simulate_cli.main, "tune": tune_cli.main,
            "reproduce": reproduce_cli.main}


def _listing(folder: pathlib.Path) -> list[str]:
    """Every file and folder below ``folder``, hidden ones included, relative."""
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))


def _one_line(stderr: str, command: str) -> str:
    lines = stderr.strip().splitlines()
    assert len(lines) == 1, stderr
    assert "Traceback" not in stderr
    assert lines[0].startswith(f"python -m flexjoint_mj.{command}: error: "), lines[0]
    return lines[0]


def _run(command, argv, capsys, monkeypatch, folder):
    """Run a command in-process in ``folder``; return (status, stdout, the stderr line)."""
    monkeypatch.chdir(folder)
    try:
        status = COMMANDS[command](argv)
    except SystemExit as exit_:  # argparse's own refusals exit inside parse_args
        status = exit_.code
    captured = capsys.readouterr()
    line = _one_line(captured.err, command) if captured.err.strip() else ""
    return status, captured.out, line


def _process(command, argv, folder, *, env=None):
    """Start a command as a real process in ``folder``."""
    environment = dict(os.environ, PYTHONPATH=str(ROOT), **(env or {}))
    return subprocess.Popen([sys.executable, "-m", f"flexjoint_mj.{command}", *argv],
                            cwd=folder, env=environment, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def _finished(command, argv, folder, *, env=None, timeout=120):
    process = _process(command, argv, folder, env=env)
    out, err = process.communicate(timeout=timeout)
    return process.returncode, out, err


def _wait_for(predicate, process, seconds=120.0):
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline and process.poll() is None:
        if predicate():
            return True
        time.sleep(0.02)
    return predicate()


# -- outputs that cannot be written, refused before the work ------------------------------


@pytest.mark.parametrize("command, argv, fragment", [
    ("simulate", SIMULATE + ["--json", "/proc/x.json"], "--json /proc/x.json: cannot write"),
    ("simulate", SIMULATE + ["--plot", "/proc/x.png"], "--plot /proc/x.png: cannot write"),
    # A swarm of minutes and a full study of ten: refused at once, not after the work.
    ("tune", ["--controller", "it2", "--particles", "150", "--iterations", "1000",
              "--out", "/proc/x.json"], "--out /proc/x.json: cannot write"),
    ("tune", TUNE + ["--checkpoint", "/proc/swarm.npz"], "PSO checkpoint /proc/swarm.npz"),
    ("reproduce", ["--out", "/proc/rep"], "--out /proc/rep: cannot create the folder"),
    ("reproduce", ["--quick", "--json", "/proc/x.json"], "--json /proc/x.json: cannot write"),
])
def test_an_unwritable_output_is_refused_before_the_work(command, argv, fragment, tmp_path,
                                                         capsys, monkeypatch):
    start = time.perf_counter()
    status, out, line = _run(command, argv, capsys, monkeypatch, tmp_path)
    assert status == 2 and fragment in line
    assert out == ""
    assert _listing(tmp_path) == []
    assert time.perf_counter() - start < 60.0  # the swarm or the study never ran


def test_renders_existing_as_a_file_is_refused_and_left_alone(tmp_path, capsys, monkeypatch):
    (tmp_path / "renders").write_text("not a folder")
    status, out, line = _run("simulate", SIMULATE, capsys, monkeypatch, tmp_path)
    assert status == 2 and "renders is a file, not a folder" in line
    assert out == "" and _listing(tmp_path) == ["renders"]
    assert (tmp_path / "renders").read_text() == "not a folder"


def test_one_bad_output_leaves_none_of_the_others(tmp_path, capsys, monkeypatch):
    argv = SIMULATE + ["--json", "r.json", "--plot", "r.png", "--save", "r.npz",
                       "--video", "/proc/x.mp4"]
    status, out, line = _run("simulate", argv, capsys, monkeypatch, tmp_path)
    assert status == 2 and "--video /proc/x.mp4: cannot write" in line
    assert out == "" and _listing(tmp_path) == []


# The controller: a file (--params), the shipped tuning (read from the package) or a preset.
_SOURCES = {"params": ["--params", "my.json"], "shipped": [], "preset": ["--preset", SMOOTH]}


@pytest.mark.parametrize("source, argv, fragment", [
    ("params", ["--json", "my.json"], "--json my.json is --params"),
    ("params", ["--json", "sub/../my.json"], "is --params"),
    ("shipped", ["--json", str(tuned_path("it2", "setpoint", tuning=DEFAULT_TUNING))],
     "is the shipped tuning"),
    ("preset", ["--plot", "r.png", "--still", "r.png"],
     "--still and --plot name the same file r.png"),
    ("preset", ["--save", "r.txt"], "must end in .npz or .csv"),
    ("preset", ["--plot", "folder"], "must end in .png"),
])
def test_an_output_that_would_clobber_an_input_or_another_output_is_refused(
        source, argv, fragment, tmp_path, capsys, monkeypatch):
    params = tmp_path / "my.json"
    save_controller(preset(SMOOTH, "it2"), params)
    before = params.read_bytes()
    shipped = tuned_path("it2", "setpoint", tuning=DEFAULT_TUNING).read_bytes()
    base = ["--scenario", "setpoint", "--duration", "0.1", "--plant", "analytic"]
    status, out, line = _run("simulate", base + _SOURCES[source] + argv, capsys, monkeypatch,
                             tmp_path)
    assert status == 2 and fragment in line
    assert out == "" and _listing(tmp_path) == ["my.json"]
    assert params.read_bytes() == before
    assert tuned_path("it2", "setpoint", tuning=DEFAULT_TUNING).read_bytes() == shipped


def test_tune_outputs_must_differ_from_each_other_and_from_the_checkpoint(tmp_path, capsys,
                                                                          monkeypatch):
    for argv, fragment in ((["--out", "a.json", "--json", "a.json"], "name the same file"),
                           (["--checkpoint", "a.json"], "must end in .npz"),
                           (["--plot", "a.npz", "--checkpoint", "a.npz"],
                            "--plot and --checkpoint name the same file")):
        status, out, line = _run("tune", TUNE + argv, capsys, monkeypatch, tmp_path)
        assert status == 2 and fragment in line, line
        assert out == "" and _listing(tmp_path) == []


# -- the size of a run ----------------------------------------------------------------------


@pytest.mark.parametrize("command, argv, fragment", [
    ("simulate", ["--scenario", "setpoint", "--duration", "1e9", "--json", "r.json"],
     "--duration 1e+09: 1e+12 samples"),
    ("simulate", ["--scenario", "setpoint", "--duration", "1e5", "--json", "r.json"],
     "--duration 100000: 1e+08 samples"),
    ("tune", ["--controller", "t1", "--particles", "100000000"], "100000000 particles"),
    ("tune", ["--controller", "t1", "--particles", "4", "--iterations", "2000000000"],
     "2000000000 iterations"),
])
def test_a_run_that_cannot_fit_in_memory_is_refused_saying_what_fits(
        command, argv, fragment, tmp_path, capsys, monkeypatch):
    start = time.perf_counter()
    status, out, line = _run(command, argv, capsys, monkeypatch, tmp_path)
    assert status == 2 and fragment in line
    assert "of memory" in line and "available, enough for" in line and "at most" in line
    assert out == "" and _listing(tmp_path) == []
    assert time.perf_counter() - start < 30.0  # nothing was allocated or simulated


def test_the_largest_run_said_to_fit_is_accepted_by_the_check(tmp_path, capsys, monkeypatch):
    status, _, line = _run("simulate", ["--scenario", "setpoint", "--duration", "1e9"], capsys,
                           monkeypatch, tmp_path)
    fits = float(line.split("enough for --duration ")[1].split()[0])
    args = simulate_cli.build_parser().parse_args(
        ["--scenario", "setpoint", "--duration", str(fits)])
    settings = simulate_cli.loop_settings(args)
    outputs = simulate_cli._output_paths(args, "setpoint", "it2")
    simulate_cli._check_size(args, settings, 1, outputs)  # does not raise
    assert 1000.0 < fits < 1e6  # hours of simulated time on this machine, not years


def test_a_frame_rate_above_the_control_rate_is_refused(tmp_path, capsys, monkeypatch):
    status, out, line = _run("simulate", SIMULATE + ["--fps", "5000", "--video", "r.mp4"],
                             capsys, monkeypatch, tmp_path)
    assert status == 2 and "--fps 5000: above the control rate of 1000 Hz" in line
    assert out == "" and _listing(tmp_path) == []


def test_both_controllers_with_save_is_refused_before_simulating(tmp_path, capsys,
                                                                 monkeypatch):
    argv = ["--scenario", "setpoint", "--controller", "both", "--duration", "0.1",
            "--save", "r.npz"]
    status, out, line = _run("simulate", argv, capsys, monkeypatch, tmp_path)
    assert status == 2 and "--save writes one trajectory" in line
    assert out == "", "refused before the table is printed"
    assert _listing(tmp_path) == []


# -- failures and signals while writing ---------------------------------------------------


def test_a_failure_while_writing_removes_every_staged_output(tmp_path, capsys, monkeypatch):
    import flexjoint_mj.filming

    def full_disk(runs, path, **kwargs):
        pathlib.Path(path).write_bytes(b"half a video")
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(flexjoint_mj.filming, "film_runs", full_disk)
    argv = SIMULATE + ["--json", "out/r.json", "--plot", "out/r.png", "--video", "out/r.mp4"]
    status, out, line = _run("simulate", argv, capsys, monkeypatch, tmp_path)
    assert status == 1 and "cannot write: [Errno 28] No space left on device" in line
    assert "MRSE (rad)" in out  # the run itself happened
    assert _listing(tmp_path) == [], "no output, no staged file, no lock, no created folder"


@pytest.mark.slow
@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGHUP, signal.SIGINT])
def test_a_signal_while_the_video_is_written_leaves_nothing(signum, tmp_path, rendering):
    previous = tmp_path / "r.json"
    previous.write_text('{"kept": true}')  # an earlier result stays as it was
    argv = ["--scenario", "setpoint", "--duration", "2", "--plant", "analytic",
            "--json", "r.json", "--plot", "r.png", "--video", "r.mp4"]
    process = _process("simulate", argv, tmp_path)
    # The video's own temporary file appears once frames are being encoded.
    assert _wait_for(lambda: any(".tmp.mp4" in name for name in os.listdir(tmp_path)),
                     process), process.communicate()
    process.send_signal(signum)
    out, err = process.communicate(timeout=120)
    assert process.returncode == 128 + signum
    name = signal.Signals(signum).name
    assert _one_line(err, "simulate").endswith(f"interrupted by {name}")
    assert _listing(tmp_path) == ["r.json"] and previous.read_text() == '{"kept": true}'


@pytest.mark.slow
def test_what_sigkill_leaves_is_removed_by_the_next_run(tmp_path, rendering):
    argv = ["--scenario", "setpoint", "--duration", "2", "--plant", "analytic",
            "--json", "r.json", "--video", "r.mp4"]
    process = _process("simulate", argv, tmp_path)
    assert _wait_for(lambda: any(".tmp.mp4" in name for name in os.listdir(tmp_path)),
                     process), process.communicate()
    process.kill()  # nothing in the process can clean up after SIGKILL
    process.communicate(timeout=60)
    left = _listing(tmp_path)
    assert any(str(process.pid) in name for name in left), left  # hidden, named by PID
    short = ["--scenario", "setpoint", "--duration", "0.1", "--plant", "analytic",
             "--json", "r.json", "--video", "r.mp4"]
    status, out, err = _finished("simulate", short, tmp_path)
    assert status == 0, err
    assert _listing(tmp_path) == ["r.json", "r.mp4"]


# -- GL only when rendering ------------------------------------------------------------------


@pytest.mark.parametrize("value, fragment", [
    ("bogus", "MUJOCO_GL=bogus is not an OpenGL backend MuJoCo knows"),
    ("osmesa", "MUJOCO_GL=osmesa: "),
])
def test_a_bad_mujoco_gl_fails_only_the_commands_that_render(value, fragment, tmp_path):
    from flexjoint_mj import _gl

    if value == "osmesa" and "osmesa" in _gl.available_backends():
        pytest.skip("OSMesa is installed here: MUJOCO_GL=osmesa is a working backend")
    env = {"MUJOCO_GL": value}
    status, out, err = _finished("simulate", SIMULATE + ["--json", "r.json"], tmp_path, env=env)
    assert (status, err) == (0, "") and "MRSE (rad)" in out
    status, out, err = _finished("tune", TUNE, tmp_path, env=env)
    assert (status, err) == (0, "") and "best cost on the twin" in out
    assert _listing(tmp_path) == ["r.json"]
    for argv in (SIMULATE + ["--json", "v.json", "--video", "v.mp4"], SIMULATE):
        status, out, err = _finished("simulate", argv, tmp_path, env=env)
        line = _one_line(err, "simulate")
        assert status == 2 and fragment in line
        assert "available on this machine: " in line or "no off-screen OpenGL backend" in line
        assert out == "", "refused before simulating"
        assert _listing(tmp_path) == ["r.json"], "no v.json, no renders/"


def test_the_package_renders_through_egl_here(tmp_path, capsys, monkeypatch, rendering):
    status, out, line = _run("simulate", SIMULATE + ["--still", "s.png"], capsys, monkeypatch,
                             tmp_path)
    assert status == 0 and line == ""
    assert _listing(tmp_path) == ["s.png"] and (tmp_path / "s.png").stat().st_size > 1000


# -- checkpoints ---------------------------------------------------------------------------


@pytest.mark.parametrize("content, fragment", [
    (b"", "is empty (0 bytes)"),
    (b"\x00\x01garbage" * 10, "is not a PSO checkpoint: not an .npz archive"),
    (b'{"controller": "t1"}', "is a JSON file"),
    (b"PK\x03\x04truncated", "is truncated or damaged"),
], ids=["empty", "garbage", "json", "truncated"])
def test_a_malformed_checkpoint_gets_one_line_naming_it(content, fragment, tmp_path, capsys,
                                                        monkeypatch):
    (tmp_path / "swarm.npz").write_bytes(content)
    status, out, line = _run("tune", TUNE + ["--checkpoint", "swarm.npz"], capsys,
                             monkeypatch, tmp_path)
    assert status == 2 and out == ""
    assert f"PSO checkpoint swarm.npz: {fragment}" in line
    assert line.endswith("delete it to start afresh")
    assert _listing(tmp_path) == ["swarm.npz"]
    assert (tmp_path / "swarm.npz").read_bytes() == content


def test_a_checkpoint_of_wrong_shapes_or_nan_is_refused(tmp_path, capsys, monkeypatch):
    checkpoint = tmp_path / "swarm.npz"
    status, _, _ = _run("tune", TUNE + ["--checkpoint", "swarm.npz"], capsys, monkeypatch,
                        tmp_path)
    assert status == 0
    with np.load(checkpoint) as data:
        sound = {name: data[name] for name in data.files}
    for name, value, fragment in (("positions", np.zeros((3, 30)), "of shape (3, 30)"),
                                  ("velocities", np.full((4, 30), np.nan), "not finite")):
        with open(checkpoint, "wb") as handle:
            np.savez(handle, **dict(sound, **{name: value}))
        status, out, line = _run("tune", TUNE[:-1] + ["3", "--checkpoint", "swarm.npz"],
                                 capsys, monkeypatch, tmp_path)
        assert status == 2 and fragment in line and line.endswith("delete it to start afresh")
        assert _listing(tmp_path) == ["swarm.npz"]


@pytest.mark.slow
def test_sigterm_keeps_the_checkpoint_and_the_resume_is_bit_for_bit(tmp_path):
    checkpoint = tmp_path / "swarm.npz"
    argv = ["--controller", "t1", "--duration", "0.3", "--particles", "4", "--seed", "5",
            "--checkpoint", "swarm.npz"]
    process = _process("tune", argv + ["--iterations", "100000"], tmp_path)

    def iterations_done() -> int:
        try:
            with np.load(checkpoint) as data:
                return json.loads(str(data["header"]))["iteration"]
        except (OSError, ValueError, KeyError):
            return 0

    assert _wait_for(lambda: iterations_done() >= 3, process), process.communicate()
    process.send_signal(signal.SIGTERM)
    out, err = process.communicate(timeout=120)
    assert process.returncode == 128 + signal.SIGTERM
    line = _one_line(err, "tune")
    assert "interrupted by SIGTERM after iteration" in line
    assert "swarm.npz holds the last finished iteration: run the same command again" in line
    assert _listing(tmp_path) == ["swarm.npz"]
    stopped_at = iterations_done()
    end = stopped_at + 2
    status, out, err = _finished("tune", argv + ["--iterations", str(end), "--json", "r.json"],
                                 tmp_path)
    assert status == 0, err
    resumed = json.loads((tmp_path / "r.json").read_text())
    assert resumed["resumed"] is True
    status, out, err = _finished("tune", [a if a != "swarm.npz" else "fresh.npz" for a in argv]
                                 + ["--iterations", str(end), "--json", "s.json"], tmp_path)
    assert status == 0, err
    straight = json.loads((tmp_path / "s.json").read_text())
    assert straight["resumed"] is False
    assert resumed["history"] == straight["history"]  # exact: every float alike
    assert resumed["best_vector"] == straight["best_vector"]
    assert resumed["best_cost"] == straight["best_cost"]


@pytest.mark.parametrize("flag, name, fragment", [
    ("--checkpoint", "swarm.npz", "PSO checkpoint swarm.npz is in use by another process"),
    ("--out", "best.json", "--out best.json is in use by another process"),
])
def test_two_runs_sharing_a_checkpoint_or_an_out_the_second_is_refused(flag, name, fragment,
                                                                       tmp_path):
    first = _process("tune", ["--controller", "t1", "--duration", "0.3", "--particles", "4",
                              "--iterations", "100000", flag, name], tmp_path)
    lock = tmp_path / f".{name}.lock"
    try:
        assert _wait_for(lock.exists, first), first.communicate()
        status, out, err = _finished("tune", TUNE + [flag, name], tmp_path)
        line = _one_line(err, "tune")
        assert status == 2 and fragment in line and f"(PID {first.pid})" in line
        assert out == ""
    finally:
        first.send_signal(signal.SIGINT)
        first.communicate(timeout=120)
    assert first.returncode == 130
    assert not lock.exists()


# -- commit together, and tune --out first ----------------------------------------------------


def test_tune_out_survives_a_failing_optional_output(tmp_path, capsys, monkeypatch):
    from flexjoint_mj.kinds import load_controller

    def broken_plot(path, history, settings):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(tune_cli, "_plot_convergence", broken_plot)
    argv = TUNE + ["--out", "best.json", "--json", "r.json", "--plot", "r.png"]
    status, out, line = _run("tune", argv, capsys, monkeypatch, tmp_path)
    assert status == 1 and "No space left on device" in line
    assert "wrote best.json" in out
    assert _listing(tmp_path) == ["best.json"], "the finished swarm is kept, nothing else"
    assert load_controller(tmp_path / "best.json").kind == "t1"


def test_tune_without_out_says_that_nothing_was_saved(tmp_path, capsys, monkeypatch):
    status, out, line = _run("tune", TUNE, capsys, monkeypatch, tmp_path)
    assert status == 0 and line == ""
    assert "not saved: give --out FILE.json" in out
    assert _listing(tmp_path) == []


def test_a_failed_report_leaves_no_results_without_report_md(tmp_path, monkeypatch):
    from types import SimpleNamespace

    from flexjoint_mj.reproduce import report

    def figures(results, out_dir, *, place=None):
        place(out_dir / "fig.png").write_bytes(b"\x89PNG figure")
        return [{"key": "fig", "file": "fig.png", "caption": "a figure"}]

    def markdown(results, payload, videos):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(report, "write_figures", figures)
    monkeypatch.setattr(report, "results_dict", lambda results, **kwargs: {"figures": []})
    monkeypatch.setattr(report, "report_markdown", markdown)
    (tmp_path / "rep").mkdir()
    (tmp_path / "rep" / "report.md").write_text("the previous report")
    results = SimpleNamespace(settings=SimpleNamespace(videos=False))
    with pytest.raises(OSError):
        report.write_outputs(results, tmp_path / "rep", wall_s=0.0, command="test",
                             extra_json=tmp_path / "copy.json")
    assert _listing(tmp_path) == ["rep", "rep/report.md"]
    assert (tmp_path / "rep" / "report.md").read_text() == "the previous report"


def test_a_damaged_cached_tuning_says_that_deleting_it_helps(tmp_path, capsys, monkeypatch):
    cache = tmp_path / "rep" / "tunings"
    cache.mkdir(parents=True)
    (cache / "t1-seed0.json").write_text("{not json")
    argv = ["--out", "rep", "--seeds", "1", "--no-videos"]
    status, out, line = _run("reproduce", argv, capsys, monkeypatch, tmp_path)
    assert status == 2 and "t1-seed0.json" in line
    assert "it is a cached tuning: delete it to redo that tuning" in line
    assert _listing(tmp_path) == ["rep", "rep/tunings", "rep/tunings/t1-seed0.json"]


# -- metrics and titles ------------------------------------------------------------------------


def test_a_tracking_run_reports_no_overshoot_or_settling(tmp_path, capsys, monkeypatch):
    argv = ["--scenario", "tracking", "--duration", "3", "--plant", "analytic",
            "--json", "r.json"]
    status, out, _ = _run("simulate", argv, capsys, monkeypatch, tmp_path)
    assert status == 0
    metrics = json.loads((tmp_path / "r.json").read_text())["metrics"]
    assert metrics["overshoot"] == [None, None] and metrics["overshoot_rad"] == [None, None]
    assert metrics["settling_time_s"] == [None, None]
    assert metrics["set_point"] == [False, False]
    overshoot_row = next(row for row in out.splitlines() if row.startswith("overshoot"))
    assert overshoot_row.split()[-2:] == ["n/a", "n/a"]


def test_a_short_set_point_reports_no_settling_beside_a_large_steady_error(tmp_path, capsys,
                                                                           monkeypatch):
    # The paper procedure's IT2, whose 0.5 s step still overshoots (the case as found).
    argv = ["--scenario", "setpoint", "--duration", "0.5", "--tuning", "paper",
            "--json", "r.json"]
    status, _, _ = _run("simulate", argv, capsys, monkeypatch, tmp_path)
    assert status == 0
    metrics = json.loads((tmp_path / "r.json").read_text())["metrics"]
    assert metrics["set_point"] == [True, True]
    assert metrics["overshoot"][1] > 0.0  # a set point: overshoot applies
    for settling, steady in zip(metrics["settling_time_s"], metrics["steady_state_error"],
                                strict=True):
        assert settling is None or steady <= 0.02
    assert metrics["settling_time_s"] == [None, None]


def test_plot_titles_name_the_disturbance_and_the_delay(tmp_path, capsys, monkeypatch):
    import flexjoint_mj.plots

    titles = []
    real = flexjoint_mj.plots.plot_runs

    def spy(runs, *, title=None, **kwargs):
        titles.append(title)
        return real(runs, title=title, **kwargs)

    monkeypatch.setattr(flexjoint_mj.plots, "plot_runs", spy)
    argv = SIMULATE + ["--disturbance", "4", "--delay", "0.02", "--plot", "r.png"]
    status, _, _ = _run("simulate", argv, capsys, monkeypatch, tmp_path)
    assert status == 0
    assert titles == ["setpoint on the analytic plant, 4 V pulse disturbance, "
                      "0.02 s feedback delay"]


def test_the_readme_describes_the_json_of_both_shapes():
    # The commands' reference moved from the README to docs/commands.md.
    commands = (ROOT / "docs" / "commands.md").read_text()
    section = commands[commands.index("## `python -m flexjoint_mj.simulate`"):
                       commands.index("## `python -m flexjoint_mj.tune`")]
    for key in ("scenario", "controller", "plant", "mrse", "max_abs_error", "peak_voltage",
                "duration", "samples"):
        assert f'"{key}"' in section, key
    assert '"controller": "both"' in section and '"runs"' in section
