"""The repository's promises to a newcomer: README commands and CI agree."""

import pathlib
import re

ROOT = pathlib.Path(__file__).resolve().parents[1]


def _last_command(script: str) -> str:
    lines = [line.strip() for line in script.splitlines()]
    commands = [line for line in lines if line and not line.startswith("#")]
    return commands[-1]


def test_ci_runs_exactly_the_readme_test_command():
    readme = (ROOT / "README.md").read_text()
    blocks = re.findall(r"```\n(.*?)\n```", readme, flags=re.S)
    test_commands = [b for b in blocks if "pytest" in b]
    assert test_commands, "README has no test command block"
    ci_command = _last_command((ROOT / ".ci" / "run").read_text())
    assert ci_command == test_commands[0].strip()


def test_readme_shows_the_main_command():
    readme = (ROOT / "README.md").read_text()
    assert "python -m flexjoint_mj.simulate --scenario tracking" in readme
