"""ctcgen.codegen.resources: gcc's call graph (-fcallgraph-info=su) parsed into frames
and edges, the worst-case stack as the deepest path (exact on hand-written graphs,
recursion refused), and measure() on a small C program whose frames and calls are
known: a 512-byte buffer one call deep."""
from __future__ import annotations

import pytest

from ctcgen.codegen.resources import measure, parse_callgraph, reachable, worst_stack

from helpers import require_tool

VCG = '''graph: { title: "x.c"
node: { title: "top" label: "top\\nx.c:3:5\\n48 bytes (static)" }
node: { title: "x.c:mid" label: "mid\\nx.c:2:12\\n32 bytes (static)" }
node: { title: "leaf" label: "leaf\\nx.c:1:12\\n16 bytes (static)" }
node: { title: "sin" label: "sin\\n<built-in>" shape : ellipse }
edge: { sourcename: "top" targetname: "x.c:mid" label: "x.c:3:20" }
edge: { sourcename: "top" targetname: "leaf" label: "x.c:3:30" }
edge: { sourcename: "x.c:mid" targetname: "leaf" label: "x.c:2:20" }
edge: { sourcename: "leaf" targetname: "sin" label: "x.c:1:20" }
}
'''


def test_the_call_graph_and_the_deepest_path() -> None:
    frames, edges = parse_callgraph(VCG)
    assert frames == {"top": 48, "mid": 32, "leaf": 16, "sin": 0}
    assert edges == {"top": {"mid", "leaf"}, "mid": {"leaf"}, "leaf": {"sin"}}
    assert worst_stack("top", frames, edges) == 48 + 32 + 16  # top -> mid -> leaf
    assert worst_stack("mid", frames, edges) == 48
    assert reachable("mid", edges) == {"mid", "leaf", "sin"}
    with pytest.raises(ValueError, match=r"^recursion through (mid|leaf)$"):
        worst_stack("top", frames, {**edges, "leaf": {"mid"}})


C = r'''
__attribute__((noinline)) static int leaf(int x) { return x * 3 + 1; }
__attribute__((noinline)) static int mid(int x) {
    volatile char buf[512];
    for (int i = 0; i < 512; i++) buf[i] = (char)(x + i);
    return leaf(buf[x & 511]);
}
int top(int x) { return mid(x) + leaf(x); }
int alone(int x) { return x + 1; }
'''


def test_measure_a_known_program() -> None:
    require_tool("gcc")
    # -O0: no tail call, so mid's buffer is in its own frame (at -O2 on x86-64, mid may
    # tail-call leaf and keep part of the buffer in the red zone below the stack pointer)
    got = measure({"p.c": C}, "p.c", ["top", "alone"], flags=("-std=c99", "-O0"), cc="gcc")
    assert got is not None and got["compiler"].startswith("gcc")
    assert got["stack_bytes"]["top"] >= 512 + got["stack_bytes"]["alone"]
    assert 0 < got["stack_bytes"]["alone"] < 64
    assert got["code_bytes"]["top"] > got["code_bytes"]["alone"] > 0
    assert got["text_bytes_total"] >= got["code_bytes"]["top"] + got["code_bytes"]["alone"]
    assert measure({"p.c": "int broken("}, "p.c", ["top"], cc="gcc") is None


def _committed(name: str) -> tuple[dict, dict[str, str]]:
    """The manifest and the sources of the committed example ``generated/NAME``."""
    import json

    from helpers import ROOT

    folder = ROOT / "generated" / name
    manifest = json.loads((folder / "manifest.json").read_text(encoding="utf-8"))
    files = {p.name: p.read_text(encoding="utf-8") for p in folder.glob(f"{name}*.[ch]")}
    return manifest, files


def test_resources_json_has_every_function_for_the_host_and_the_cortex_m4() -> None:
    """resources.json's figures (ctcgen.codegen.emit.measured_resources) list every public
    function with a positive code size and stack, for the host and, asked for, for the
    Cortex-M4F (its own compiler and flags: Thumb code, not the host's measured again)."""
    require_tool("gcc", "arm-none-eabi-gcc")
    from ctcgen.codegen.emit import measured_resources
    from ctcgen.codegen.resources import TARGETS

    manifest, files = _committed("double_pendulum")
    public = {fn["c_name"] for fn in manifest["functions"]}
    record = measured_resources(manifest, files, ("cortex-m4",))
    arm = record["targets"]["cortex-m4"]
    assert record["compiler"].endswith("(x86_64)") and arm["compiler"].endswith("(arm)")
    assert arm["flags"] == list(TARGETS["cortex-m4"][1])
    for r in (record, arm):
        assert set(r["code_bytes"]) == set(r["stack_bytes"]) == public
        assert all(isinstance(v, int) and v > 0 for v in r["code_bytes"].values())
        # a Thumb leaf function may push nothing: 0 bytes of stack
        assert all(isinstance(v, int) and v >= 0 for v in r["stack_bytes"].values())
        assert r["text_bytes_total"] >= max(r["code_bytes"].values())
    assert arm["code_bytes"] != record["code_bytes"]
    # the expression function of forward_dynamics_derivatives is counted in it (one
    # function that evaluates M's factor, qdd and the derivatives)
    fdd = "double_pendulum_forward_dynamics_derivatives"
    assert record["code_bytes"][fdd] > record["code_bytes"]["double_pendulum_mass_matrix"]


def test_a_target_without_its_compiler_says_why(monkeypatch: pytest.MonkeyPatch) -> None:
    import ctcgen.codegen.emit as emit

    monkeypatch.setattr(emit, "compiler", lambda: None)
    monkeypatch.setattr(emit, "target_compiler", lambda target: None)
    manifest, files = _committed("pendulum")
    record = emit.measured_resources(manifest, files, ("cortex-m4",))
    assert record["compiler"] is None and "tried $CC, gcc, cc" in record["reason"]
    arm = record["targets"]["cortex-m4"]
    assert arm["compiler"] is None and "arm-none-eabi-gcc" in arm["reason"]
    assert "targets" not in emit.measured_resources(manifest, files)  # only when asked

