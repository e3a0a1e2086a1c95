"""The wheel: built from the checkout, installed elsewhere and run from elsewhere.

An editable install hides packaging mistakes, since the checkout is on hand: the
models were once found as ``<package>/../models``, which only a checkout has. Here the
wheel is installed into a bare target directory and the command runs from a third
directory, with only that target on ``PYTHONPATH``.
"""

import json
import math
import os
import pathlib
import shutil
import subprocess
import sys
import zipfile

import pytest

pytestmark = pytest.mark.slow

ROOT = pathlib.Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "flexjoint_mj"
MODEL_FILES = sorted(p.name for p in (ROOT / "models").glob("*.xml"))
TUNING_FILES = sorted(p.relative_to(PACKAGE / "data" / "tuned").as_posix()
                      for p in (PACKAGE / "data" / "tuned").rglob("*.json"))

# Left out of the copy that is built: version control, environments, build leftovers
# and caches. tests/ and renders/ are copied, so that the wheel is seen to leave them out.
_NOT_SOURCES = shutil.ignore_patterns(
    ".git", ".venv", "venv", "build", "dist", "*.egg-info", "__pycache__",
    ".pytest_cache", ".hypothesis",
)
_TIMEOUT_S = 300  # per command; a hung build or run fails instead of stalling the suite


def _run(args, **kwargs) -> subprocess.CompletedProcess:
    completed = subprocess.run(args, capture_output=True, text=True, timeout=_TIMEOUT_S,
                               **kwargs)
    assert completed.returncode == 0, (
        f"{' '.join(map(str, args))} exited {completed.returncode}\n"
        f"stdout:\n{completed.stdout}\nstderr:\n{completed.stderr}"
    )
    return completed


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> pathlib.Path:
    """The wheel built from a copy of the checkout."""
    work = tmp_path_factory.mktemp("wheel")
    # A copy, because building in place writes build/ into the checkout, and a
    # build/lib left by an earlier layout would go into the wheel with the new one.
    source = work / "source"
    shutil.copytree(ROOT, source, ignore=_NOT_SOURCES)
    dist = work / "dist"
    _run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation",
          "--quiet", "-w", str(dist), str(source)])
    (built,) = dist.glob("flexjoint_mj-*.whl")
    return built


@pytest.fixture(scope="module")
def site(wheel, tmp_path_factory) -> pathlib.Path:
    """A directory holding only the installed wheel."""
    target = tmp_path_factory.mktemp("site")
    _run([sys.executable, "-m", "pip", "install", "--no-deps", "--quiet", "--target",
          str(target), str(wheel)])
    return target


def test_wheel_holds_every_package_the_models_and_the_tunings(wheel):
    names = set(zipfile.ZipFile(wheel).namelist())
    for xml in MODEL_FILES:
        assert f"flexjoint_mj/models/{xml}" in names
    for tuning in TUNING_FILES:
        assert f"flexjoint_mj/data/tuned/{tuning}" in names
    # pyproject.toml lists the packages by hand (discovery cannot see the mapped
    # models), so a new subpackage left off that list must fail here.
    for init in PACKAGE.rglob("__init__.py"):
        assert init.relative_to(ROOT).as_posix() in names
    assert MODEL_FILES and TUNING_FILES


def test_wheel_holds_nothing_from_tests_or_renders(wheel):
    names = zipfile.ZipFile(wheel).namelist()
    tops = {name.split("/", 1)[0] for name in names}
    assert {top for top in tops if not top.endswith(".dist-info")} == {"flexjoint_mj"}
    outside = {p.name for folder in ("tests", "renders")
               for p in (ROOT / folder).iterdir() if p.is_file()}
    assert not {pathlib.PurePosixPath(name).name for name in names} & outside


def test_installed_wheel_simulates_from_another_directory(site, tmp_path):
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    # Only the target: the checkout (editable install or not) must play no part, and
    # the working directory, first on sys.path under -m, is neither of the two.
    env = dict(os.environ, PYTHONPATH=str(site))
    env.setdefault("MUJOCO_GL", "egl")
    probe = (
        "import json, flexjoint_mj, flexjoint_mj.controllers as c, flexjoint_mj.plant as p;"
        "print(json.dumps({'package': flexjoint_mj.__file__, 'scene': str(p.SCENE_XML),"
        " 'tuned_dir': str(c.TUNED_DIR),"
        " 'tuned': sorted(str(f) for f in c.TUNED_DIR.rglob('*.json'))}))"
    )
    found = json.loads(_run([sys.executable, "-c", probe], cwd=elsewhere, env=env).stdout)
    for path in [found["package"], found["scene"], *found["tuned"]]:
        assert pathlib.Path(path).resolve().is_relative_to(site.resolve()), path
    assert pathlib.Path(found["scene"]).is_file()
    tuned_dir = pathlib.Path(found["tuned_dir"])
    assert sorted(pathlib.Path(f).relative_to(tuned_dir).as_posix()
                  for f in found["tuned"]) == TUNING_FILES

    # The PD: what is tested is the installed package, and its law compiles in a few
    # seconds where the IT2's compiles in about 27 (no numba cache travels in a wheel).
    _run([sys.executable, "-m", "flexjoint_mj.simulate", "--scenario", "setpoint",
          "--controller", "pd", "--duration", "0.5", "--json", "out.json"], cwd=elsewhere,
         env=env)
    record = json.loads((elsewhere / "out.json").read_text())
    assert record["plant"] == "mujoco"
    assert record["controller_source"].startswith("shipped ")
    assert math.isfinite(record["mrse"]) and record["mrse"] > 0.0
