"""The documentation runs: the examples of README.md and docs/*.md, their links and their tables.

The convention (docs/development.md, "Examples that run"):
- a ```python block is a whole program: it runs as written in a fresh process (each block on its
  own, so that any one block can be copied alone);
- a ```bash run block (the info string "bash run"; it renders as any bash block) holds commands
  that run: each line (after `#` comments are dropped) starts with `frogslider` or `python`, and
  runs without a shell, exit status 0 expected;
- any other block (```bash, ```sh, ```text, ```toml, ...) is not run.
Every example runs from a view of the repository root: a temporary folder holding a link to each
top-level entry of the checkout, except dist/ (the FMUs this session builds from the current
code, as the Quick start does) and out/ (empty). So the examples read the repository, use
current FMUs, and what they write (under out/) lands in the temporary folder; the checkout's
`git status` is checked to be the same afterwards.

Every relative link (and #anchor) in those files resolves; pages that other branches bring
(EXPECTED_ELSEWHERE) may be missing until they are merged, which one test reports as a skip.
"""
from __future__ import annotations

import ast
import importlib.util
import os
import re
import shlex
import shutil
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
# pages linked from the README whose branches are merged separately
EXPECTED_ELSEWHERE = {"docs/compliance.md", "docs/sweeps.md", "docs/sanitizers.md",
                      "docs/thermal_tail.md"}
# optional extras: an example importing one of these skips where it is not installed
EXTRAS = {"libcosimpy": "masters", "dask": "sweep", "distributed": "sweep"}
TIMEOUT = 60  # s per example
README_MAX_LINES = 250

FENCE = re.compile(r"^```(.*?)\s*$")  # the info string: a language, then words such as "run"


@dataclass(frozen=True)
class Block:
    page: Path
    line: int          # line of the first code line (1-based)
    lang: str          # the fence's info string ("python", "bash run", "sh", ...)
    code: str

    @property
    def id(self) -> str:
        return f"{self.page.relative_to(ROOT).as_posix()}:{self.line}"


def blocks(page: Path) -> list[Block]:
    """The fenced code blocks of a Markdown page."""
    out, lang, start, body = [], None, 0, []
    for n, line in enumerate(page.read_text().splitlines(), 1):
        m = FENCE.match(line)
        if lang is None and m:
            lang, start, body = m.group(1), n + 1, []
        elif lang is not None and line.strip() == "```":
            out.append(Block(page, start, lang, "\n".join(body) + "\n"))
            lang = None
        elif lang is not None:
            body.append(line)
    assert lang is None, f"{page}: unclosed code block from line {start - 1}"
    return out


ALL = [b for p in PAGES for b in blocks(p)]
PYTHON = [b for b in ALL if b.lang.split()[:1] == ["python"]]
BASH = [b for b in ALL if b.lang.split() == ["bash", "run"]]


def commands(block: Block) -> list[tuple[int, list[str]]]:
    """(line, argv) of each command of a ```bash block (a trailing backslash continues)."""
    out, pending, first = [], "", 0
    for i, line in enumerate(block.code.splitlines()):
        if not pending:
            first = block.line + i
        pending += line
        if pending.endswith("\\"):
            pending = pending[:-1] + " "
            continue
        argv = shlex.split(pending, comments=True)
        pending = ""
        if argv:
            out.append((first, argv))
    return out


@pytest.fixture(scope="module")
def view(tmp_path_factory, fmu_path):
    """The repository root as the examples see it (see the module's docstring): the session's
    FrogSlider.fmu and a FrogSliderSI.fmu built here."""
    base = tmp_path_factory.mktemp("docs")
    root = base / "root"
    root.mkdir()
    for entry in ROOT.iterdir():
        if entry.name not in ("dist", "out", ".git"):
            (root / entry.name).symlink_to(entry)
    (root / "out").mkdir()
    (root / "dist").mkdir()
    shutil.copy(fmu_path, root / "dist" / "FrogSlider.fmu")
    r = subprocess.run([sys.executable, str(ROOT / "build_fmu.py"), "--units", "si", "--out",
                        str(root / "dist")], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    return root


@pytest.fixture(scope="module")
def git_status():
    """The checkout's status before the examples run (None outside a git checkout)."""
    return _git_status()


def _git_status():
    if shutil.which("git") is None or not (ROOT / ".git").exists():
        return None
    r = subprocess.run(["git", "status", "--porcelain", "--untracked-files=all"], cwd=ROOT,
                       capture_output=True, text=True)
    return r.stdout if r.returncode == 0 else None


def environment(root: Path) -> dict:
    tmp = root.parent / "tmp"
    tmp.mkdir(exist_ok=True)
    env = dict(os.environ, MPLBACKEND="Agg", PYTHONDONTWRITEBYTECODE="1", TMPDIR=str(tmp),
               MPLCONFIGDIR=str(tmp / "matplotlib"))
    env["PATH"] = os.pathsep.join([str(Path(sys.executable).parent), env.get("PATH", "")])
    env.pop("PYTHONPATH", None)
    return env


def missing_extras(code: str) -> list[str]:
    names = set()
    for node in ast.walk(ast.parse(code)):
        if isinstance(node, ast.Import):
            names |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
            names.add(node.module.split(".")[0])
    return [f"{n} (extra [{EXTRAS[n]}])" for n in sorted(names & set(EXTRAS))
            if importlib.util.find_spec(n) is None]


@pytest.mark.parametrize("block", PYTHON, ids=[b.id for b in PYTHON])
def test_python_example_runs(block, view, git_status):
    missing = missing_extras(block.code)
    if missing:
        pytest.skip(f"not installed: {', '.join(missing)}")
    # padded so that a traceback's line numbers are the page's
    code = "\n" * (block.line - 1) + block.code
    r = subprocess.run([sys.executable, "-c", code], cwd=view, env=environment(view),
                       capture_output=True, text=True, timeout=TIMEOUT)
    assert r.returncode == 0, f"{block.id} failed:\n{r.stdout[-1500:]}\n{r.stderr[-3000:]}"


@pytest.mark.parametrize("block", BASH, ids=[b.id for b in BASH])
def test_bash_example_runs(block, view, git_status):
    exe = {"python": sys.executable,
           "frogslider": shutil.which("frogslider", path=str(Path(sys.executable).parent))}
    cmds = commands(block)
    assert cmds, f"{block.id}: an empty ```bash run block"
    for line, argv in cmds:
        assert argv[0] in exe, (f"{block.page.name}:{line}: a ```bash run line must start with "
                                f"`frogslider` or `python` (use ```bash for other commands): "
                                f"{shlex.join(argv)}")
        assert exe[argv[0]], "the frogslider command is not installed (pip install -e .)"
        r = subprocess.run([exe[argv[0]], *argv[1:]], cwd=view, env=environment(view),
                           capture_output=True, text=True, timeout=TIMEOUT)
        assert r.returncode == 0, (f"{block.page.name}:{line}: `{shlex.join(argv)}` exit "
                                   f"{r.returncode}:\n{r.stdout[-1500:]}\n{r.stderr[-3000:]}")


def test_examples_left_the_checkout_alone(view, git_status):
    """Runs after the examples (pytest keeps the file's order): nothing written into the
    checkout (outside ignored folders such as __pycache__)."""
    if git_status is None:
        pytest.skip("not a git checkout")
    assert _git_status() == git_status


# --------------------------------------------------------------------------- links
LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)")


def prose(page: Path) -> str:
    """The page without its code blocks and inline code (links there are not links)."""
    text = re.sub(r"^```.*?^```", "", page.read_text(), flags=re.S | re.M)
    return re.sub(r"`[^`\n]*`", "", text)


def anchors(page: Path) -> set[str]:
    """GitHub's heading anchors: lower case, punctuation dropped, spaces to hyphens."""
    out = set()
    for line in re.sub(r"^```.*?^```", "", page.read_text(), flags=re.S | re.M).splitlines():
        m = re.match(r"^#{1,6}\s+(.*?)\s*#*\s*$", line)
        if m:
            title = m.group(1).replace("`", "").lower()
            out.add(re.sub(r"[^\w\- ]", "", title).replace(" ", "-"))
    return out


def links():
    for page in PAGES:
        for target in LINK.findall(prose(page)):
            if not re.match(r"^[a-z][a-z0-9+.-]*:", target):  # not http:, mailto:, ...
                yield page, target


def test_every_relative_link_resolves():
    bad, elsewhere = [], set()
    for page, target in links():
        path, _, anchor = target.partition("#")
        dest = (page.parent / path).resolve() if path else page
        rel = dest.relative_to(ROOT).as_posix() if dest.is_relative_to(ROOT) else str(dest)
        if not dest.exists():
            if rel in EXPECTED_ELSEWHERE:
                elsewhere.add(rel)
            else:
                bad.append(f"{page.relative_to(ROOT)}: {target} (no {rel})")
        elif anchor and dest.suffix == ".md" and anchor not in anchors(dest):
            bad.append(f"{page.relative_to(ROOT)}: {target} (no heading #{anchor} in {rel})")
    assert not bad, "broken links:\n" + "\n".join(bad)


def test_pages_of_other_branches_are_merged():
    linked = {(p.parent / t.partition("#")[0]).resolve() for p, t in links()}
    missing = sorted(n for n in EXPECTED_ELSEWHERE if (ROOT / n).resolve() in linked
                     and not (ROOT / n).exists())
    if missing:
        pytest.skip(f"linked but not merged yet: {', '.join(missing)}")


def test_every_page_is_on_the_readme_map():
    readme = {(ROOT / t.partition("#")[0]).resolve() for p, t in links() if p.name == "README.md"}
    unlisted = [p.relative_to(ROOT).as_posix() for p in PAGES[1:] if p.resolve() not in readme]
    assert not unlisted, f"docs pages the README does not link: {unlisted}"


def test_readme_is_short():
    n = len((ROOT / "README.md").read_text().splitlines())
    assert n <= README_MAX_LINES, f"README.md has {n} lines (at most {README_MAX_LINES})"


# --------------------------------------------------------------------------- interface tables
def declared(view, model: str) -> dict:
    """name -> (causality, unit, start) from the built FMU's modelDescription (generated from
    fmu_src/<model>/interface.py)."""
    from fmpy import read_model_description
    md = read_model_description(str(view / "dist" / f"{model}.fmu"))
    return {v.name: (v.causality, v.unit or "1" if v.type == "Real" else v.type,
                     None if v.start is None else float(v.start) if v.type == "Real" else v.start)
            for v in md.modelVariables}


def table_after(page: Path, heading: str) -> list[list[str]]:
    """The rows of the first table under the heading (cells stripped, header and rule dropped)."""
    lines = page.read_text().splitlines()
    i = next(n for n, line in enumerate(lines) if line.startswith("#") and heading in line)
    while not lines[i].startswith("|"):
        i += 1
    rows = []
    while i < len(lines) and lines[i].startswith("|"):
        rows.append([c.strip() for c in lines[i].strip().strip("|").split("|")])
        i += 1
    return rows[2:]


def name_of(cell: str) -> str:
    m = re.match(r"`([^`]+)`", cell)
    assert m, f"no `name` in the cell {cell!r}"
    return m.group(1)


@pytest.mark.parametrize("model", ["FrogSlider", "FrogSliderSI"])
def test_fmu_page_lists_the_interface(view, model):
    """docs/fmu.md's table of each FMU: every variable, with its causality, unit and start."""
    want = declared(view, model)
    rows = table_after(ROOT / "docs" / "fmu.md", f"## {model} ")
    got = {}
    for name, causality, unit, start, *_ in rows:
        got[name_of(name)] = (causality, unit,
                              None if not start else float(start) if unit != "Boolean" else start)
    assert got == want


def test_readme_glance_table_lists_inputs_and_outputs(view):
    """The README's table: both FMUs' inputs and outputs with their units, parameters by name."""
    want = {m: declared(view, m) for m in ("FrogSlider", "FrogSliderSI")}
    rows = table_after(ROOT / "README.md", "at a glance")
    seen = {m: {} for m in want}
    params = {m: set() for m in want}
    for causality, tau, tau_unit, si, si_unit in rows:
        for model, cell, unit in (("FrogSlider", tau, tau_unit), ("FrogSliderSI", si, si_unit)):
            if causality == "parameters":
                params[model] |= set(re.findall(r"`([^`]+)`", cell))
            else:
                seen[model][name_of(cell)] = (causality, unit)
    for model, decl in want.items():
        io = {n: (c, u) for n, (c, u, _) in decl.items() if c in ("input", "output")}
        assert seen[model] == io, model
        assert params[model] == {n for n, (c, _, _) in decl.items() if c == "parameter"}, model
