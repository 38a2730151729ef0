"""What the stages import: no module imports a later stage, and loading a description
needs neither SymPy nor CasADi.

LAYERS lists the stages earliest first, each with its modules (named as files:
``robot`` is generator/robot.py, ``bindings.kernel`` is bindings/kernel.py,
``__init__`` the ctcgen package itself). A module may import modules of its own layer
and of earlier ones, at module level or inside a function. A new module must be added
to the table, so that whoever adds it decides where it belongs; a name in the table
without a file (a module another branch adds) is ignored.
"""
from __future__ import annotations

import ast
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from helpers import ROOT

LAYERS: list[tuple[str, tuple[str, ...]]] = [
    # neutral helpers that import no stage (control: the gains and P, NumPy only)
    ("base", ("__init__", "codes", "errors", "expressions", "files", "resources", "progress",
              "spatial", "control")),
    # the description stage, in three steps: the data model (no YAML, no checks), the
    # hardened YAML node reader, then the readers (YAML, URDF, overlays, scenarios),
    # the validation they share, and loader, which picks the reader by suffix
    ("description: data model", ("robot",)),
    ("description: node reader", ("nodes",)),
    ("description: readers and validation", ("validation", "overlay", "yaml_format", "urdf",
                                             "loader", "description", "scenario", "logs")),
    ("model", ("kinematics",)),
    # formulation: what every formulation provides (the protocol, Route, SX utilities)
    # (parameters: pi's names and the base-parameter map, numpy only)
    # (adaptive: the Slotine-Li law's reference and default settings, numpy only)
    ("formulations", ("formulation", "translate", "dynamics", "lowering", "parameters",
                      "adaptive", "recursive", "reference")),
    # functions: the kernel table; kernels: its CasADi Functions from a formulation;
    # rates is here, not with the commands, because emit writes its control-rate report
    # into the manifest
    # (robust: the robust law's sampled bound, which emit writes into the build)
    ("kernel table and codegen", ("functions", "kernels", "casadi_c", "emit", "rates",
                                  "robust", "templates")),
    ("bindings", ("bindings", "bindings.build", "bindings.kernel")),
    ("pipeline", ("pipeline",)),
    ("commands", ("verify", "simulate", "animate", "show", "excite", "identify", "tune", "cli")),
]
#: Folders of the modules outside generator/ (the first part of their name).
FOLDERS = {"bindings": "bindings", "templates": "templates"}


def _rank() -> dict[str, int]:
    rank: dict[str, int] = {}
    for i, (_, modules) in enumerate(LAYERS):
        for name in modules:
            assert name not in rank, f"{name} is in LAYERS twice"
            rank[name] = i
    return rank


def _file(name: str) -> Path:
    """generator/robot.py for "robot", bindings/__init__.py for "bindings", ..."""
    head, _, rest = name.partition(".")
    if name == "__init__":
        return ROOT / "generator" / "__init__.py"
    if head in FOLDERS:
        return ROOT / FOLDERS[head] / (f"{rest}.py" if rest else "__init__.py")
    return ROOT / "generator" / f"{name}.py"


def _modules() -> list[str]:
    """Every module of the package, by table name."""
    names = [p.stem for p in sorted((ROOT / "generator").glob("*.py"))]
    names += ["bindings" if p.stem == "__init__" else f"bindings.{p.stem}"
              for p in sorted((ROOT / "bindings").glob("*.py"))]
    return names


def _package(name: str) -> list[str]:
    """The dotted package that ``name``'s file is in (for relative imports)."""
    return ["ctcgen", "bindings"] if name.startswith("bindings") else ["ctcgen"]


def _target(dotted: str) -> str | None:
    """ctcgen.X.Y -> "X.Y" (the package itself: "__init__"); None if not ctcgen's."""
    parts = dotted.split(".")
    if parts[0] != "ctcgen":
        return None
    return ".".join(parts[1:]) or "__init__"


def imports(name: str, source: str) -> list[tuple[int, str, str]]:
    """(line, the enclosing function or "module level", imported module's table name)
    for every import of a ctcgen module in ``source``, anywhere in the file."""
    found: list[tuple[int, str, str]] = []

    def visit(node: ast.AST, where: str) -> None:
        for child in ast.iter_child_nodes(node):
            inner = f"in {child.name}()" if isinstance(
                child, (ast.FunctionDef, ast.AsyncFunctionDef)) else where
            if isinstance(child, ast.Import):
                for alias in child.names:
                    t = _target(alias.name)
                    if t is not None:
                        found.append((child.lineno, where, t))
            elif isinstance(child, ast.ImportFrom):
                if child.level:
                    base = _package(name)[:len(_package(name)) - child.level + 1]
                    dotted = ".".join(base + ([child.module] if child.module else []))
                else:
                    dotted = child.module or ""
                t = _target(dotted)
                if t is None:
                    continue
                targets = []  # from ctcgen import __version__ / a submodule
                for alias in child.names:
                    sub = alias.name if t == "__init__" else f"{t}.{alias.name}"
                    sub = sub if _file(sub).is_file() else t
                    if sub not in targets:
                        targets.append(sub)
                found.extend((child.lineno, where, sub) for sub in targets)
            visit(child, inner)

    visit(ast.parse(source), "module level")
    return found


def violations(name: str, source: str) -> list[str]:
    """One line per import of ``source`` (module ``name``) from a later layer or of a
    module that is not in LAYERS."""
    rank = _rank()
    out = []
    for line, where, target in imports(name, source):
        if target not in rank:
            out.append(f"{_file(name).relative_to(ROOT)}:{line} ({where}) imports "
                       f"ctcgen.{target}, which is not in LAYERS")
        elif rank[target] > rank[name]:
            out.append(f"{_file(name).relative_to(ROOT)}:{line} ({where}) imports "
                       f"ctcgen.{target} of the later layer {LAYERS[rank[target]][0]!r} "
                       f"from the layer {LAYERS[rank[name]][0]!r}; move what it needs "
                       "to an earlier module, or pass it in")
    return out


def test_every_module_has_a_layer() -> None:
    rank = _rank()
    missing = [str(_file(n).relative_to(ROOT)) for n in _modules() if n not in rank]
    assert not missing, (f"{', '.join(missing)}: not in LAYERS of tests/test_layers.py; "
                         "add each to the layer of the stage it belongs to")


def test_no_module_imports_a_later_layer() -> None:
    rank = _rank()
    found = []
    for name in _modules():
        if name in rank:  # the test above reports the others
            found += violations(name, _file(name).read_text(encoding="utf-8"))
    assert not found, "imports against the layers:\n" + "\n".join(found)


def test_the_check_sees_every_kind_of_import() -> None:
    """Module level, inside functions, relative, absolute and ``from ctcgen import``."""
    source = textwrap.dedent("""
        from .robot import WORLD
        from . import __version__
        import ctcgen.nodes
        def f():
            from .pipeline import build
            from ctcgen.bindings.kernel import load_kernel
            from ctcgen import cli
        class C:
            def g(self):
                import ctcgen.newcomer
    """)
    assert [(t, w) for _, w, t in imports("nodes", source)] == [
        ("robot", "module level"), ("__init__", "module level"), ("nodes", "module level"),
        ("pipeline", "in f()"), ("bindings.kernel", "in f()"), ("cli", "in f()"),
        ("newcomer", "in g()")]
    found = violations("nodes", source)
    assert len(found) == 4, found  # robot, __init__ and nodes itself are allowed
    assert ("generator/nodes.py:6 (in f()) imports ctcgen.pipeline of the later layer "
            "'pipeline' from the layer 'description: node reader'") in found[0]
    assert "ctcgen.newcomer, which is not in LAYERS" in found[-1]
    assert imports("bindings.kernel", "from .build import x\n") == \
        [(1, "module level", "bindings.build")]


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
