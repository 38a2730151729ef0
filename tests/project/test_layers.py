"""What the stages import: no package imports a later stage, and loading a description
needs neither SymPy nor CasADi.

The stages are the folders of generator/ (and bindings/, which the build compiles
with), earliest first in STAGES; a module may import its own stage's modules and
earlier stages', at module level or inside a function. ``ctcgen`` itself (the
public API, generator/__init__.py) may be imported by any module: it imports no
stage at import time. A new folder must be given its place in STAGES, so that whoever
adds it decides where it belongs; pyproject.toml's package list must name it too.
"""
from __future__ import annotations

import ast
import subprocess
import sys
import textwrap
import tomllib
from pathlib import Path

import pytest

from helpers import ROOT

#: The stages, earliest first: (package, what it holds).
STAGES: list[tuple[str, str]] = [
    ("core", "helpers every stage may use: errors, codes, files, progress, geometry"),
    ("description", "readers and validation -> one frozen RobotDescription"),
    ("model", "the numeric tree, the formulations, parameters, the numeric reference"),
    ("control", "gains, the laws' numerics, robust bounds, adaptive settings, rates"),
    ("codegen", "the kernel table, the plan, CasADi C, the manifest and rendering"),
    ("templates", "the Jinja templates codegen renders (no Python beyond the package)"),
    ("bindings", "the cffi compile and the Kernel loader"),
    ("pipeline", "build: the stages chained, the output folder"),
    ("commands", "what runs on a build: verify, simulate, tune, identify, ..."),
    ("cli", "the command line, one module per subcommand"),
]
#: Where each stage's files are: generator/STAGE, except these top-level folders.
TOP_LEVEL = {"bindings": "bindings", "templates": "templates"}


def _folder(stage: str) -> Path:
    return ROOT / TOP_LEVEL.get(stage, f"generator/{stage}")


def _rank() -> dict[str, int]:
    """Each stage's place; ``ctcgen.__main__`` (``python -m ctcgen``, the command line's
    entry) comes after all of them."""
    return {**{stage: i for i, (stage, _) in enumerate(STAGES)}, "__main__": len(STAGES)}


def _modules() -> dict[str, Path]:
    """Every module of the package: its dotted name under ctcgen -> its file."""
    found = {"__init__": ROOT / "generator" / "__init__.py"}
    roots = [(ROOT / "generator", ""), *((ROOT / folder, f"{stage}.")
                                         for stage, folder in TOP_LEVEL.items())]
    for root, prefix in roots:
        for path in sorted(root.rglob("*.py")):
            rel = path.relative_to(root).with_suffix("")
            if rel == Path("__init__") and not prefix:
                continue
            parts = list(rel.parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            found[prefix + ".".join(parts) if parts else prefix.rstrip(".")] = path
    return found


def stage_of(module: str) -> str:
    """The stage (first part of the dotted name) of a module; "__init__" for ctcgen."""
    return module.split(".")[0]


def _target(dotted: str) -> str | None:
    """ctcgen.X.Y -> "X.Y" (the package itself: "__init__"); None if not ctcgen's."""
    parts = dotted.split(".")
    if parts[0] != "ctcgen":
        return None
    return ".".join(parts[1:]) or "__init__"


def _type_checking(node: ast.AST) -> bool:
    """``if TYPE_CHECKING:`` (or ``typing.TYPE_CHECKING``): imports only mypy runs."""
    if not isinstance(node, ast.If):
        return False
    test = node.test
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or \
        (isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


def imports(name: str, source: str, *, run_time: bool = False) -> list[tuple[int, str, str]]:
    """(line, the enclosing function or "module level", imported module under ctcgen)
    for every import of a ctcgen module in ``source`` (module ``name``), anywhere in the
    file; relative imports are resolved against ``name``'s package. ``run_time``: leave
    out the imports under ``if TYPE_CHECKING:`` (never executed), and resolve
    ``from PACKAGE import MODULE`` to the module."""
    found: list[tuple[int, str, str]] = []
    known = _modules() if run_time else {}
    package = ["ctcgen", *name.split(".")[:-1]] if name != "__init__" else ["ctcgen"]
    if name != "__init__" and _modules().get(name, Path()).name == "__init__.py":
        package = ["ctcgen", *name.split(".")]

    def visit(node: ast.AST, where: str) -> None:
        for child in ast.iter_child_nodes(node):
            if run_time and _type_checking(child):
                for other in child.orelse:  # the else branch does run
                    visit(ast.Module(body=[other], type_ignores=[]), where)
                continue
            inner = f"in {child.name}()" if isinstance(
                child, (ast.FunctionDef, ast.AsyncFunctionDef)) else where
            if isinstance(child, ast.Import):
                for alias in child.names:
                    t = _target(alias.name)
                    if t is not None:
                        found.append((child.lineno, where, t))
            elif isinstance(child, ast.ImportFrom):
                if child.level:
                    base = package[:len(package) - child.level + 1]
                    dotted = ".".join(base + ([child.module] if child.module else []))
                else:
                    dotted = child.module or ""
                t = _target(dotted)
                if t is not None and run_time:
                    sub = [f"{t}.{a.name}" if t != "__init__" else a.name for a in child.names]
                    modules = [m for m in sub if m in known]
                    found.extend((child.lineno, where, m) for m in modules)
                    if len(modules) < len(sub):  # names of the package itself
                        found.append((child.lineno, where, t))
                elif t is not None:
                    found.append((child.lineno, where, t))
            visit(child, inner)

    visit(ast.parse(source), "module level")
    return found


def violations(name: str, source: str, path: str) -> list[str]:
    """One line per import of ``source`` (module ``name``, in file ``path``) from a later
    stage or from a folder that is not in STAGES."""
    rank = _rank()
    out = []
    own = stage_of(name)
    for line, where, target in imports(name, source):
        stage = stage_of(target)
        if stage == "__init__" or stage == own:
            continue
        if stage not in rank:
            out.append(f"{path}:{line} ({where}) imports ctcgen.{target}, whose stage "
                       f"{stage!r} is not in STAGES")
        elif own == "__init__" or rank[stage] > rank[own]:
            out.append(f"{path}:{line} ({where}) imports ctcgen.{target} of the later "
                       f"stage {stage!r} from the stage {own!r}; move what it needs to an "
                       "earlier stage, or pass it in")
    return out


def test_every_folder_is_a_stage_and_a_package() -> None:
    """Every folder of generator/ is a stage in STAGES, and pyproject.toml lists it and
    every package inside one (commands/simulation/)."""
    rank = _rank()
    folders = sorted(p.name for p in (ROOT / "generator").iterdir()
                     if p.is_dir() and p.name != "__pycache__")
    assert folders, "no stage folders under generator/"
    missing = [f for f in folders if f not in rank]
    assert not missing, (f"generator/{', generator/'.join(missing)}: not in STAGES of "
                         "tests/project/test_layers.py; add each where its stage belongs")
    loose = sorted(p.name for p in (ROOT / "generator").glob("*.py")
                   if p.name not in {"__init__.py", "__main__.py"})
    assert not loose, f"modules outside a stage's folder: {loose}"
    packages = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"][
        "packages"]
    for stage, _ in STAGES:
        assert _folder(stage).is_dir(), f"{stage}: in STAGES but {_folder(stage)} is missing"
        assert f"ctcgen.{stage}" in packages, f"pyproject.toml's packages lack ctcgen.{stage}"
        assert (_folder(stage) / "__init__.py").is_file(), f"{_folder(stage)}: no __init__.py"
    inner = sorted("ctcgen." + ".".join(init.parent.relative_to(ROOT / "generator").parts)
                   for init in (ROOT / "generator").glob("*/*/**/__init__.py"))
    unlisted = [name for name in inner if name not in packages]
    assert not unlisted, f"pyproject.toml's packages lack the sub-packages {unlisted}"


def test_no_module_imports_a_later_stage() -> None:
    found = []
    for name, path in _modules().items():
        found += violations(name, path.read_text(encoding="utf-8"),
                            str(path.relative_to(ROOT)))
    assert not found, "imports against the stages:\n" + "\n".join(found)


#: The analyses a build's plan runs (ctcgen.codegen.plan), which rendering may not run
#: itself: it prints the plan.
ANALYSES = ("control.rates", "control.robust", "control.adaptive", "model.reference")


def _imported_modules(name: str) -> dict[str, int]:
    """Every ctcgen module that module ``name`` imports -> the line: as :func:`imports`
    finds them, and ``from PACKAGE import MODULE`` as PACKAGE.MODULE too."""
    source = _modules()[name].read_text(encoding="utf-8")
    at = {line: t for line, _, t in imports(name, source)}
    found = {t: line for line, t in at.items()}
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.ImportFrom) and node.lineno in at:
            found.update({f"{at[node.lineno]}.{a.name}": node.lineno for a in node.names})
    return found


def test_rendering_runs_no_analysis() -> None:
    """codegen.emit (the manifest and the files) imports none of the analyses: their
    numbers reach it through codegen.plan's Plan; codegen.plan is what imports them."""
    found = [f"generator/codegen/emit.py:{line} imports ctcgen.{t}"
             for t, line in _imported_modules("codegen.emit").items() if t in ANALYSES]
    assert not found, ("rendering runs an analysis; move it to codegen.plan:\n"
                       + "\n".join(found))
    planned = _imported_modules("codegen.plan")
    assert {"control.rates", "control.robust", "control.adaptive"} <= set(planned), planned
    # the check sees the forms an import of an analysis may take
    assert set(_imported_modules("codegen.plan")) >= {"control", "control.adaptive"}


def test_the_check_sees_every_kind_of_import() -> None:
    """Module level, inside functions, relative, absolute and ``from ctcgen import``."""
    source = textwrap.dedent("""
        from .robot import WORLD
        from ctcgen import __version__
        import ctcgen.core.errors
        def f():
            from ..pipeline.stages import build
            from ctcgen.bindings.kernel import load_kernel
            from ctcgen.commands import verify
        class C:
            def g(self):
                import ctcgen.newcomer.thing
    """)
    assert [(t, w) for _, w, t in imports("description.nodes", source)] == [
        ("description.robot", "module level"), ("__init__", "module level"),
        ("core.errors", "module level"), ("pipeline.stages", "in f()"),
        ("bindings.kernel", "in f()"), ("commands", "in f()"), ("newcomer.thing", "in g()")]
    found = violations("description.nodes", source, "generator/description/nodes.py")
    assert len(found) == 4, found  # its own stage, ctcgen and core are allowed
    assert found[0] == ("generator/description/nodes.py:6 (in f()) imports "
                        "ctcgen.pipeline.stages of the later stage 'pipeline' from the stage "
                        "'description'; move what it needs to an earlier stage, or pass it in")
    assert "ctcgen.newcomer.thing, whose stage 'newcomer' is not in STAGES" in found[-1]
    assert imports("bindings.kernel", "from .build import x\n") == \
        [(1, "module level", "bindings.build")]


def import_cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The cycles of an import graph (module -> the modules it imports): each strongly
    connected component of two or more modules, sorted (Tarjan's algorithm)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def connect(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                connect(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            connect(v)
    return sorted(found)


def import_graph() -> dict[str, set[str]]:
    """Module -> the ctcgen modules it imports when it runs (module level and inside
    functions; ``if TYPE_CHECKING:`` left out), itself excluded."""
    graph: dict[str, set[str]] = {}
    for name, path in _modules().items():
        graph[name] = {t for _, _, t in imports(name, path.read_text(encoding="utf-8"),
                                                run_time=True) if t != name}
    return graph


def test_no_modules_import_each_other() -> None:
    """No import cycle among the modules, counting imports inside functions: a module
    that needs another's helper and is needed by it shows that one of them holds
    something of the other's stage (move it, so that imports go one way)."""
    found = import_cycles(import_graph())
    assert not found, "modules that import each other (directly or round a cycle):\n" + \
        "\n".join(" -> ".join(c) for c in found)


def test_the_cycle_check_finds_cycles() -> None:
    """The check sees a cycle through a function-level import (the one there was, between
    parameters and recursive), a longer one, and none in a one-way chain or through an
    import only mypy runs; ``from PACKAGE import MODULE`` counts as that module."""
    a = "from .recursive import x\n"
    b = "def f():\n    from .parameters import base\n"
    c = "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from .recursive import y\n"
    graph = {"model.parameters": {t for *_, t in imports("model.parameters", a, run_time=True)},
             "model.recursive": {t for *_, t in imports("model.recursive", b, run_time=True)}}
    assert import_cycles(graph) == [["model.parameters", "model.recursive"]]
    assert imports("model.parameters", c, run_time=True) == []
    assert imports("model.parameters", c) == [(3, "module level", "model.recursive")]
    assert imports("cli.main", "from ..commands import verify\n", run_time=True) == \
        [(1, "module level", "commands.verify")]
    assert import_cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert import_cycles({"a": {"b"}, "b": {"c"}, "c": set()}) == []


def test_the_public_api_imports_no_stage() -> None:
    """``import ctcgen`` (generator/__init__.py) imports no stage: every public name is
    imported on first use."""
    source = (ROOT / "generator" / "__init__.py").read_text()
    assert imports("__init__", source) == []


@pytest.mark.parametrize("path", ["examples/rrbot.urdf", "examples/arm3.yaml"])
def test_loading_a_description_imports_neither_sympy_nor_casadi(path: str) -> None:
    """In a fresh interpreter: ``ctcgen.load_description`` of a URDF and of a YAML file
    (validation included, which computes the gains' settling constant) leaves SymPy and
    CasADi unimported, and so does ``ctcgen.description``, which re-exports it."""
    code = textwrap.dedent(f"""
        import sys
        import ctcgen
        desc = ctcgen.load_description({path!r})
        import ctcgen.description
        assert ctcgen.description.load_description({path!r}) == desc
        print(desc.nq, sorted(m for m in ("sympy", "casadi") if m in sys.modules))
    """)
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          cwd=ROOT, timeout=120)
    assert proc.returncode == 0, proc.stderr[-3000:]
    nq, heavy = proc.stdout.split(" ", 1)
    assert int(nq) > 0
    assert heavy.strip() == "[]", f"loading {path} imported {heavy.strip()}"
