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


# Text the repository ships: code, docs, tests, scripts, the curated renders' texts.
SHIPPED_TEXT = ("*.py", "*.md", "*.toml", "*.json", "*.xml", "*.txt", "*.cfg", "run")
SKIPPED_DIRS = {".git", ".venv", "venv", "build", "dist", "__pycache__", ".pytest_cache"}
# Projects whose own issue trackers the code may cite ("numba issue #1833").
CITED_TRACKERS = {"numba", "mujoco", "numpy", "scipy", "dask", "distributed", "pytest",
                  "llvmlite", "mediapy", "matplotlib", "ruff"}
ISSUE = re.compile(r"(?:(\w+)\s+)?\b[Ii]ssues?\s+#?\d+")
# Written so that these lines do not match themselves.
ELSEWHERE = re.compile(r"\.\./shar[e]d|/wor[k]/|/roo[t]/|/hom[e]/\w+")


def _shipped_text_files():
    for path in sorted(ROOT.rglob("*")):
        relative = path.relative_to(ROOT)
        if not path.is_file() or SKIPPED_DIRS & set(relative.parts[:-1]):
            continue
        if relative.parts[0] == "renders" and relative.suffix not in (".md",):
            continue  # the outputs of commands, not text the project writes
        if any(path.match(pattern) for pattern in SHIPPED_TEXT):
            yield relative, path.read_text(encoding="utf-8", errors="replace")


def test_no_file_points_outside_the_repository_or_at_its_tracker():
    found = []
    for relative, text in _shipped_text_files():
        for number, line in enumerate(text.splitlines(), 1):
            if ELSEWHERE.search(line):
                found.append(f"{relative}:{number}: {line.strip()}")
            for match in ISSUE.finditer(line):
                if (match.group(1) or "").lower() not in CITED_TRACKERS:
                    found.append(f"{relative}:{number}: {line.strip()}")
    assert not found, "\n".join(found)


def test_the_scan_above_finds_what_it_looks_for():
    # The patterns themselves: a check that cannot fail would prove nothing.
    # Built from pieces, so that this file holds no such path itself.
    assert ELSEWHERE.search("see " + "/".join(["..", "sha" + "red", "notes.md"]))
    assert ELSEWHERE.search("cd " + "/".join(["", "wo" + "rk", "main"]) + " && make")
    assert ISSUE.search("as " + "issue" + " 9 asks").group(1) == "as"
    assert ISSUE.search("numba issue #1833").group(1) == "numba"
    assert sum(1 for _ in _shipped_text_files()) > 100


README_MAX_LINES = 200  # a newcomer's page: the rest belongs in docs/
FENCE = re.compile(r"^\s*(```|~~~)")
LINK = re.compile(r"!?\[[^\]]*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")
HTML_LINK = re.compile(r"""(?:src|href)\s*=\s*["']([^"']+)["']""")
HEADING = re.compile(r"^(#{1,6})\s+(.*?)\s*#*\s*$")
CODE_SPAN = re.compile(r"(`+)(.+?)\1")


def _prose_lines(text: str):
    """The lines of a Markdown text outside fenced code blocks, with their numbers."""
    fenced = False
    for number, line in enumerate(text.splitlines(), 1):
        if FENCE.match(line):
            fenced = not fenced
            continue
        if not fenced:
            yield number, line


def _anchor(heading: str) -> str:
    """GitHub's anchor of a heading: markup dropped, lowercase, punctuation
    dropped, spaces to hyphens."""
    text = re.sub(r"!?\[([^\]]*)\]\([^)]*\)", r"\1", heading)  # a link keeps its text
    text = text.replace("`", "").strip().lower()
    text = re.sub(r"[^\w\- ]", "", text)
    return text.replace(" ", "-")


def _anchors(path: pathlib.Path) -> set[str]:
    seen: dict[str, int] = {}
    anchors = set()
    for _, line in _prose_lines(path.read_text(encoding="utf-8")):
        match = HEADING.match(line)
        if not match:
            continue
        base = _anchor(match.group(2))
        count = seen.get(base, 0)
        seen[base] = count + 1
        anchors.add(base if count == 0 else f"{base}-{count}")  # GitHub numbers repeats
    return anchors


def _relative_links(path: pathlib.Path):
    for number, line in _prose_lines(path.read_text(encoding="utf-8")):
        prose = CODE_SPAN.sub("", line)  # `[x](y)` in code is not a link
        for target in LINK.findall(prose) + HTML_LINK.findall(prose):
            if re.match(r"^[a-z][a-z0-9+.-]*:", target, flags=re.I):
                continue  # https:, mailto: and the like: not files of the repository
            yield number, target


def _documents():
    return [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]


def test_the_readme_stays_short():
    lines = (ROOT / "README.md").read_text(encoding="utf-8").splitlines()
    assert len(lines) <= README_MAX_LINES, f"README.md has {len(lines)} lines"


def test_every_relative_link_of_the_readme_and_the_docs_points_at_what_exists():
    broken = []
    for document in _documents():
        for number, target in _relative_links(document):
            file_part, _, anchor = target.partition("#")
            where = f"{document.relative_to(ROOT)}:{number}: {target}"
            linked = (document.parent / file_part).resolve() if file_part else document
            if not linked.exists():
                broken.append(f"{where} (no such file)")
            elif anchor and linked.suffix == ".md" and anchor not in _anchors(linked):
                broken.append(f"{where} (no such heading)")
    assert not broken, "\n".join(broken)


def test_the_link_check_finds_what_it_looks_for(tmp_path):
    # The check itself, on a page made to fail and to pass: GitHub's anchor rule.
    assert _anchor("Sensors (`--sensors ideal|realistic|FILE.json`, `--noise-seed N`)") == \
        "sensors---sensors-idealrealisticfilejson---noise-seed-n"
    assert _anchor("`simulate --json`") == "simulate---json"
    assert _anchor("Two tuning procedures, and why the paper's is not the default") == \
        "two-tuning-procedures-and-why-the-papers-is-not-the-default"
    page = tmp_path / "page.md"
    page.write_text("# A title\n\n## Notes\n\n## Notes\n\n```\n# not a heading\n"
                    "[in code](missing.md)\n```\n"
                    "[ok](page.md#a-title) [ok](#notes-1) `[code](missing.md)` "
                    "[bad](missing.md) [bad](page.md#not-a-heading) "
                    "[web](https://example.org/x.md)\n", encoding="utf-8")
    assert _anchors(page) == {"a-title", "notes", "notes-1"}
    assert [target for _, target in _relative_links(page)] == [
        "page.md#a-title", "#notes-1", "missing.md", "page.md#not-a-heading"]
