"""The documentation cannot drift from the code: the site builds with ``mkdocs build
--strict`` (broken links, anchors and Python references fail), the C API page is what
docs/gen_c_api.py writes from the kernel table, and every command and Python block of
README.md and docs/*.md runs as written.

Blocks. A fenced block in ``sh``, ``console``, ``bash`` or ``python`` is run; other
languages (``text`` for output, ``yaml``, ``c``, ``cmake``, ...) are not. The comment on
the line before a block may say:

- ``<!-- not-run: REASON -->``: not run here (a cross-compile, a ROS system, the user's own
  files); the reason is required;
- ``<!-- run-by: tests/FILE.py::TEST -->``: run by that test, which checks what the block
  computes (the test must exist);
- ``<!-- same-as: PAGE -->``: the same text as a block of PAGE, which is run there;
- ``<!-- given: PYTHON -->`` (python blocks): the names the block takes as given (``q``,
  ``k``), defined first, in the page's namespace.

Each page's blocks run in order in one working folder of their own that holds a copy of
examples/ (and tests/fixtures), so later blocks use what earlier ones built; the examples
the page builds are first copied from the session's shared builds (conftest.py ``built``),
so a ``ctcgen build examples/arm3.yaml`` finds them up to date. ``ctcgen ...`` commands run
in-process (``ctcgen.cli.app.main``), anything with a pipe or redirection in bash; the two
install commands are checked rather than run (``pip install ".[EXTRA]"``: the extra exists;
``python3 -m pytest``: the command .ci/run runs), as is nothing else.
"""
from __future__ import annotations

import contextlib
import io
import os
import re
import shlex
import shutil
import subprocess
import sys
import tomllib
from dataclasses import dataclass
from pathlib import Path

import pytest

from helpers import ROOT, require

RUN = ("sh", "console", "bash", "python")
PAGES = ["README.md", *sorted(p.relative_to(ROOT).as_posix() for p in (ROOT / "docs").glob("*.md"))]
#: Examples whose shared builds (conftest.py ``built``) a page's folder starts with.
SEEDED = ("pendulum", "double_pendulum", "arm3")
#: Other builds an earlier page made (generated/NAME -> its folder), which later pages
#: that name them start with too (e.g. the URDF of the README's tour).
_POOL: dict[str, Path] = {}
#: What a page's runnable blocks need beyond ctcgen, told by what they contain.
NEEDS = {r"\.xacro\b": "xacro", r"--plot|--animate|\.plot\(|animate\(|plot_estimates": "matplotlib",
         r"\bidentify\b|\bexcite\b": "cvxpy"}
_MARK = re.compile(r"<!--\s*(not-run|run-by|same-as|given):(.*?)-->", re.DOTALL)


@dataclass(frozen=True)
class Block:
    page: str
    line: int
    lang: str
    text: str
    mark: str = ""      # not-run, run-by, same-as, given or ""
    value: str = ""     # the mark's reason, test, page or code


def blocks(page: str) -> list[Block]:
    """The fenced blocks of ``page`` (at the start of a line), with the mark before each."""
    lines = (ROOT / page).read_text(encoding="utf-8").splitlines()
    found, i = [], 0
    while i < len(lines):
        fence = re.match(r"```(\w*)", lines[i])
        if not fence:
            i += 1
            continue
        end = next(j for j in range(i + 1, len(lines)) if lines[j].startswith("```"))
        k = i - 1  # the comment right before the fence (it may span lines)
        while k >= 0 and lines[k].strip() and not lines[k].lstrip().startswith("<!--"):
            k -= 1
        comment = "\n".join(lines[k:i]) if k >= 0 and lines[i - 1].rstrip().endswith("-->") \
            else ""
        m = _MARK.search(comment)
        found.append(Block(page, i + 1, fence.group(1), "\n".join(lines[i + 1:end]) + "\n",
                           m.group(1) if m else "", m.group(2).strip() if m else ""))
        i = end + 1
    return found


def _commands(block: Block) -> list[str]:
    """The command lines of a shell block: continuations joined; console: the ``$`` lines."""
    text = block.text.replace("\\\n", " ")
    lines = text.splitlines()
    if block.lang == "console":
        lines = [ln[2:] for ln in lines if ln.startswith("$ ")]
    return [ln for ln in lines if ln.strip() and not ln.lstrip().startswith("#")]


def _extras() -> set[str]:
    pyproject = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    return set(pyproject["project"]["optional-dependencies"])


def _run_command(line: str, cwd: Path, where: str) -> None:
    from ctcgen.cli.app import main

    if re.search(r"[|<>;`]|\$\(", line.split("#", 1)[0]):  # a shell's: run in bash
        proc = subprocess.run(["bash", "-e", "-o", "pipefail", "-c", line], cwd=cwd,
                              capture_output=True, text=True, timeout=300)
        assert proc.returncode == 0, f"{where}: {line}\n{proc.stdout}{proc.stderr}"
        return
    tokens = shlex.split(line, comments=True)
    commands: list[list[str]] = [[]]
    for t in tokens:
        if t == "&&":
            commands.append([])
        else:
            commands[-1].append(t)
    for argv in commands:
        if argv[0] == "ctcgen":
            out, err = io.StringIO(), io.StringIO()
            with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
                rc = main(argv[1:])
            assert rc == 0, \
                f"{where}: {' '.join(argv)} -> exit {rc}\n{out.getvalue()}{err.getvalue()}"
        elif argv[:4] in (["python3", "-m", "pip", "install"], ["python", "-m", "pip", "install"]):
            for spec in argv[4:]:  # an install of ctcgen with extras: the extras exist
                m = re.fullmatch(r"(?:\.|ctcgen)(?:\[([\w,-]+)\])?", spec)
                assert m, f"{where}: {spec!r} is not ctcgen: mark the block not-run"
                wanted = set(filter(None, (m.group(1) or "").split(",")))
                assert wanted <= _extras(), f"{where}: no extra {wanted - _extras()}"
        elif argv in (["python3", "-m", "pytest"], ["python", "-m", "pytest"]):
            ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8")
            assert "python3 -m pytest\n" in ci, f"{where}: .ci/run no longer runs {line!r}"
        else:
            exe = [sys.executable, *argv[1:]] if argv[0] in ("python", "python3") else argv
            proc = subprocess.run(exe, cwd=cwd, capture_output=True, text=True, timeout=300)
            assert proc.returncode == 0, f"{where}: {line}\n{proc.stdout}{proc.stderr}"


def _seed(page_blocks: list[Block], cwd: Path, built) -> None:
    """The folder a page's blocks run in: examples/, tests/fixtures, and the shared builds
    of the examples its blocks use."""
    shutil.copytree(ROOT / "examples", cwd / "examples")
    (cwd / "tests").mkdir()
    (cwd / "tests" / "fixtures").symlink_to(ROOT / "tests" / "fixtures")
    text = "".join(b.text + (b.value if b.mark == "given" else "") for b in page_blocks)
    for name in SEEDED:
        if re.search(rf"examples/{name}\.yaml|generated/{name}\b", text):
            shutil.copytree(built(name).out_dir, cwd / "generated" / name)
    for name, folder in _POOL.items():
        if re.search(rf"examples/{name}\.urdf|generated/{name}\b", text):
            shutil.copytree(folder, cwd / "generated" / name, dirs_exist_ok=True)


def _pool(cwd: Path) -> None:
    """Offer the builds of a page's blocks to the pages after it."""
    for manifest in sorted((cwd / "generated").glob("*/manifest.json")):
        name = manifest.parent.name
        if name not in SEEDED:
            _POOL.setdefault(name, manifest.parent)


def _check_marks(page_blocks: list[Block]) -> None:
    for b in page_blocks:
        where = f"{b.page}:{b.line}"
        if b.mark == "not-run":
            assert len(b.value) >= 10, f"{where}: not-run needs a reason"
        elif b.mark == "run-by":
            path, _, test = b.value.partition("::")
            assert (ROOT / path).is_file() and re.search(
                rf"^def {re.escape(test)}\(", (ROOT / path).read_text(encoding="utf-8"),
                re.MULTILINE), f"{where}: run-by {b.value}: no such test"
        elif b.mark == "same-as":
            assert any(o.text == b.text and o.lang == b.lang and not o.mark
                       for o in blocks(b.value)), f"{where}: differs from the blocks of {b.value}"
        elif b.mark == "given":
            assert b.lang == "python", f"{where}: given: is for python blocks"


@pytest.mark.parametrize("page", PAGES)
def test_every_block_runs_as_written(page: str, tmp_path: Path, built,
                                     monkeypatch: pytest.MonkeyPatch) -> None:
    page_blocks = blocks(page)
    _check_marks(page_blocks)
    runnable = [b for b in page_blocks if b.lang in RUN and b.mark in ("", "given")]
    skipped = [b for b in page_blocks if b.lang in RUN and b.mark not in ("", "given")]
    print(f"{page}: {len(runnable)} block(s) run, {len(skipped)} not run here "
          f"({', '.join(f'{b.line}: {b.mark}' for b in skipped) or 'none'})")
    if not runnable:
        return
    text = "".join(b.text + b.value for b in runnable)
    for pattern, module in NEEDS.items():
        if re.search(pattern, text):
            require(module)  # skips here without it; fails under CI=true
    _seed(runnable, tmp_path, built)
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("MPLBACKEND", "Agg")
    monkeypatch.setenv("PATH", f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}")
    namespace: dict[str, object] = {"__name__": "__docs__"}
    for b in runnable:
        where = f"{page}:{b.line}"
        if b.lang == "python":
            if b.mark == "given":
                exec(compile(b.value, f"{where} (given)", "exec"), namespace)  # noqa: S102 -- the docs' own code
            exec(compile(b.text, where, "exec"), namespace)  # noqa: S102 -- the docs' own code
        else:
            for line in _commands(b):
                _run_command(line, tmp_path, where)
    _pool(tmp_path)


def test_marks_are_counted_and_known() -> None:
    """Every runnable-language block is run or says why not; the count is what the report
    gives (printed with -s)."""
    ran = skipped = 0
    for page in PAGES:
        for b in blocks(page):
            if b.lang in RUN:
                ran += b.mark in ("", "given")
                skipped += b.mark not in ("", "given")
            assert b.lang != "shell", f"{page}:{b.line}: write sh"
    print(f"docs blocks: {ran} run, {skipped} not run here")
    assert ran >= 10  # a parser that found no block would pass every page


def test_c_api_page_is_what_the_table_writes() -> None:
    sys.path.insert(0, str(ROOT / "docs"))
    try:
        import gen_c_api
    finally:
        sys.path.remove(str(ROOT / "docs"))
    assert (ROOT / "docs" / "c-api.md").read_text(encoding="utf-8") == gen_c_api.page(), \
        "docs/c-api.md is out of date: run python docs/gen_c_api.py"


def test_no_internal_issue_numbers_in_user_facing_text() -> None:
    """No page names the tracker's issues, the developers' sittings or a path of the
    machine they worked on: a reader has none of them."""
    for page in PAGES:
        text = (ROOT / page).read_text(encoding="utf-8")
        found = re.findall(r".{0,30}(?:\bissues? \d+|\bsittings?\b|/work/).{0,30}", text,
                           re.IGNORECASE)
        assert not found, f"{page}: {found}"


def test_site_builds_strict(tmp_path: Path) -> None:
    require("mkdocs")
    require("mkdocstrings")
    env = {**os.environ, "CTCGEN_DOCS_API_SRC": str(tmp_path / "api-src"),
           "NO_MKDOCS_2_WARNING": "1"}
    proc = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "-q",
                           "-f", str(ROOT / "mkdocs.yml"), "-d", str(tmp_path / "site")],
                          cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    site = tmp_path / "site"
    for page in ("getting-started", "c-api", "python-api", "verification", "commands"):
        assert (site / page / "index.html").is_file(), page
    api = (site / "python-api" / "index.html").read_text(encoding="utf-8")
    assert 'id="ctcgen.bindings.kernel.Kernel.bind"' in api  # mkdocstrings found the class


def test_readme_links_resolve() -> None:
    """README.md is not a page of the site (whose links mkdocs checks): its relative links
    name files of the repo."""
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    links = re.findall(r"\]\(([^)#\s]+)(#[^)\s]+)?\)", text)
    assert len(links) > 10
    for target, _ in links:
        assert "://" in target or (ROOT / target).exists(), f"README.md: no {target}"


def test_python_api_page_documents_every_public_name() -> None:
    """docs/python-api.md has a mkdocstrings entry for each name of ``ctcgen._PUBLIC`` (at
    the module that defines it) and for Kernel."""
    import ctcgen

    text = (ROOT / "docs" / "python-api.md").read_text(encoding="utf-8")
    entries = set(re.findall(r"^::: (\S+)$", text, re.MULTILINE))
    wanted = {f"{module}.{attr}" for module, attr in ctcgen._PUBLIC.values()}
    assert wanted | {"ctcgen.bindings.kernel.Kernel"} <= entries, wanted - entries
