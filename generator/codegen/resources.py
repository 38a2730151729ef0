"""Stack and code size of generated C, measured with a compiler.

``gcc -fstack-usage -fcallgraph-info=su`` reports each function's own frame and the
call graph; the worst-case stack of a public function is the deepest path through its
callees (generated code has no recursion, so the graph is a DAG). Code size is the
size of each function's symbol in the object file (``nm -S``).
"""
from __future__ import annotations

import os
import re
import shutil
import subprocess
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

FLAGS = ("-std=c99", "-O2")

#: The targets ``resources.json`` can hold besides the host's figures (``"targets"``,
#: on request: ``ctcgen build --resources-targets cortex-m4``): name -> (compiler,
#: flags). ``cortex-m4``: the firmware Makefile's ``ARM_FLAGS`` (a Cortex-M4F, hard
#: single-precision floating point: a double build calls software floating point).
TARGETS: dict[str, tuple[str, tuple[str, ...]]] = {
    "cortex-m4": ("arm-none-eabi-gcc", (*FLAGS, "-mcpu=cortex-m4", "-mthumb",
                                        "-mfpu=fpv4-sp-d16", "-mfloat-abi=hard")),
}


def compiler() -> str | None:
    """The host C compiler used for measuring (CC, else gcc, else cc), or None."""
    for name in (os.environ.get("CC"), "gcc", "cc"):
        if name and shutil.which(name):
            return name
    return None


def target_compiler(target: str) -> str | None:
    """The compiler of ``target`` (:data:`TARGETS`) if it is on the PATH, else None."""
    cc = TARGETS[target][0]
    return cc if shutil.which(cc) else None


def _version(cc: str) -> str:
    out = subprocess.run([cc, "--version"], capture_output=True, text=True, check=False)
    first = out.stdout.splitlines()[0] if out.stdout else cc
    m = re.search(r"(\d+\.\d+(\.\d+)?)", first)
    family = "clang" if "clang" in first else ("gcc" if "gcc" in first or "GCC" in first
                                                 else Path(cc).name)
    return f"{family} {m.group(1) if m else ''}".strip()


def _machine(cc: str) -> str:
    out = subprocess.run([cc, "-dumpmachine"], capture_output=True, text=True, check=False)
    return out.stdout.strip().split("-")[0] or "host"


def parse_callgraph(text: str) -> tuple[dict[str, int], dict[str, set[str]]]:
    """Own stack per function and call edges from a gcc ``.ci`` (VCG) file, by function
    name (gcc titles a static function ``file.c:name``; ``nm`` names it ``name``)."""
    frames: dict[str, int] = {}
    edges: dict[str, set[str]] = {}

    def name(title: str) -> str:
        return title.rpartition(":")[2]

    for m in re.finditer(r'node:\s*\{\s*title:\s*"([^"]+)"\s*label:\s*"([^"]*)"', text):
        title, label = name(m.group(1)), m.group(2)
        su = re.search(r"(\d+) bytes", label)
        frames[title] = max(frames.get(title, 0), int(su.group(1)) if su else 0)
    for m in re.finditer(r'edge:\s*\{\s*sourcename:\s*"([^"]+)"\s*targetname:\s*"([^"]+)"',
                         text):
        edges.setdefault(name(m.group(1)), set()).add(name(m.group(2)))
    return frames, edges


def worst_stack(fn: str, frames: dict[str, int], edges: dict[str, set[str]],
                _seen: frozenset[str] = frozenset()) -> int:
    """Own frame plus the deepest callee chain (external functions, e.g. libm, count 0)."""
    if fn in _seen:
        raise ValueError(f"recursion through {fn}")
    callees = edges.get(fn, set())
    deepest = max((worst_stack(c, frames, edges, _seen | {fn}) for c in callees), default=0)
    return frames.get(fn, 0) + deepest


def measure(sources: dict[str, str], c_files: str | Sequence[str], public: list[str],
            flags: tuple[str, ...] = FLAGS, cc: str | None = None) -> dict[str, Any] | None:
    """Compile ``c_files`` (one name, or several compiled as separate translation units
    and measured as one program), with the other ``sources`` beside them, and return, per
    public function, the worst-case stack [bytes] and code size [bytes]; None without a
    compiler."""
    cc = cc or compiler()
    if cc is None:
        return None
    units = [c_files] if isinstance(c_files, str) else list(c_files)
    frames: dict[str, int] = {}
    edges: dict[str, set[str]] = {}
    sizes: dict[str, int] = {}
    total = 0
    nm_tool = nm_for(cc)
    with tempfile.TemporaryDirectory() as tmp:
        for name, text in sources.items():
            (Path(tmp) / name).write_text(text, encoding="utf-8")
        for unit in units:
            obj = Path(tmp) / f"{Path(unit).stem}.o"
            cmd = [cc, *flags, "-fstack-usage", "-fcallgraph-info=su", "-c", unit, "-o",
                   str(obj)]
            proc = subprocess.run(cmd, cwd=tmp, capture_output=True, text=True, check=False)
            ci = obj.with_suffix(".ci")
            if proc.returncode != 0 or not ci.is_file():
                return None
            # a function defined in one unit is an external node (0 bytes) in another
            own, calls = parse_callgraph(ci.read_text(encoding="utf-8", errors="replace"))
            for fn, frame in own.items():
                frames[fn] = max(frames.get(fn, 0), frame)
            for fn, callees in calls.items():
                edges.setdefault(fn, set()).update(callees)
            nm = subprocess.run([nm_tool, "-S", "--defined-only", str(obj)],
                                capture_output=True, text=True, check=False).stdout
            for line in nm.splitlines():
                parts = line.split()
                if len(parts) == 4 and parts[2] in "tT":
                    size = int(parts[1], 16)
                    sizes[parts[3]] = max(sizes.get(parts[3], 0), size)  # a static copy each
                    total += size
    stack = {fn: worst_stack(fn, frames, edges) for fn in public}
    return {"compiler": f"{_version(cc)} {' '.join(flags)} ({_machine(cc)})",
            "stack_bytes": stack,
            "code_bytes": {fn: sum(sizes.get(g, 0) for g in reachable(fn, edges))
                           for fn in public},
            "text_bytes_total": total}


def nm_for(cc: str) -> str:
    """The ``nm`` that reads ``cc``'s objects (a cross compiler's own, by its prefix)."""
    name = Path(cc).name
    prefix = name[: -len(name.rpartition("-")[2])] if name.startswith("arm-none-eabi") else ""
    return f"{prefix}nm"


def reachable(fn: str, edges: dict[str, set[str]]) -> set[str]:
    """``fn`` and every function it calls, directly or not."""
    out, stack = set(), [fn]
    while stack:
        f = stack.pop()
        if f not in out:
            out.add(f)
            stack.extend(edges.get(f, ()))
    return out
