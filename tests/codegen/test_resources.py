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
