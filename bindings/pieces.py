"""A large expression function of NAME.c rewritten for a fast compile: its long-lived values
kept in memory, and the function cut into pieces compiled in parallel.

CasADi writes an SX Function as one straight-line C function: local variables ``a0..``
(reused as values die), one assignment a line, results stored as ``res[i][j]=aK;``. On a
function of 25,000-40,000 operations, hundreds of values are live at once, and gcc spends
most of its time deciding which of them to keep in 16 registers ("LRA hard reg
assignment" about half of gcc -O1's time; docs/performance.md, "Build time of large
trees"). :func:`rewrite` makes that decision in the source instead:

- a value used more than :data:`SPILL_DISTANCE` statements after it was last written or
  loaded goes through a ``volatile`` work array ``w``: stored right after the statement that
  computes it, loaded again just before such a use (a compiler may neither drop nor merge a
  volatile access, so the value does not stay live in a register over the distance);
- a function of more than :data:`PIECE_OPERATIONS` statements is cut into pieces, each a
  function of its own (``NAME_cg_F_pieceJ``) that ``bindings.build.split_sources`` puts in a
  translation unit of its own, compiled in parallel with the others; a value that one piece
  computes and a later one reads goes through ``w`` the same way. The function itself then
  holds ``w`` on its stack and calls its pieces in turn.

Every statement is kept verbatim and in order, and a load or store is a copy of a double
(or float), exact: the same IEEE operations on the same operands in the same order, so the
results are the same bit for bit (tests/pipeline/test_large_builds.py compares them). The
cuts are placed, within a quarter of a piece around each even share of the statements,
where the fewest values are live. The portable NAME.c (what users embed) is not rewritten:
this is for the extension's build only.
"""
from __future__ import annotations

import bisect
import heapq
import re
from dataclasses import dataclass

#: The most statements a piece holds (about as many CasADi operations: one a line).
PIECE_OPERATIONS = 4000

#: A value read more than this many statements after it was computed or last loaded is read
#: from the work array ``w`` (stored there once, right after it is computed).
SPILL_DISTANCE = 100

_VAR = re.compile(r"\ba\d+\b")
_STATEMENT = re.compile(r"  (?P<target>a\d+|res\[\d+\]\[\d+\])=(?P<value>[^;]*);")
_HEAD = re.compile(r"(?P<comment>/\* [^\n]*\*/\n)(?P<attr>\w+) static int (?P<name>\w+)"
                   r"\(const (?P<real>double|float)\*\* arg, (?P=real)\*\* res\) \{\n")
_DECLARATION = re.compile(r"  (?:double|float) a\d+(?:, a\d+)*;")


@dataclass(frozen=True)
class Rewritten:
    """An expression function rewritten by :func:`rewrite`: ``function``, its definition
    (without ``static``; with pieces, the driver that calls them), and each piece's name
    and definition, in the order they run (none where it was not cut)."""

    function: str
    pieces: tuple[str, ...]
    definitions: tuple[str, ...]


def _statements(body: list[str]) -> list[tuple[str | None, tuple[str, ...]]] | None:
    """(variable written, or None for a result; variables read) of each line of ``body``;
    None where a line is not a statement as CasADi writes one."""
    out = []
    for line in body:
        m = _STATEMENT.fullmatch(line)
        if m is None:
            return None
        target = m.group("target")
        out.append((target if target.startswith("a") else None,
                    tuple(sorted(set(_VAR.findall(m.group("value")))))))
    return out


def _live_counts(statements: list[tuple[str | None, tuple[str, ...]]]) -> list[int]:
    """How many variables are live just before each statement (and, last, at the end)."""
    live: set[str] = set()
    counts = [0] * (len(statements) + 1)
    for i in range(len(statements) - 1, -1, -1):
        target, reads = statements[i]
        if target is not None:
            live.discard(target)
        live.update(reads)
        counts[i] = len(live)
    return counts


def _cuts(counts: list[int], n: int, pieces: int) -> list[int]:
    """The statement indices where pieces start (0 first): near each ``k n / pieces``, the
    one of fewest live variables within a quarter of a piece either side."""
    size = n / pieces
    cuts = [0]
    for k in range(1, pieces):
        lo = max(cuts[-1] + 1, round(k * size - size / 4))
        hi = min(n - 1, round(k * size + size / 4))
        cuts.append(min(range(lo, hi + 1), key=lambda i: (counts[i], abs(i - k * size))))
    return cuts


#: A compiler barrier after every this many stores (to ``res`` or ``w``) of an expression
#: function the extension compiles in a unit of its own (:func:`with_barriers`).
BARRIER_STORES = 64

_STORE = re.compile(r"  (?:res|w)\[")


def with_barriers(text: str, barrier: str, every: int | None = None) -> str:
    """``text`` (definitions of expression functions) with the statement ``barrier`` (an
    empty ``asm volatile`` with a "memory" clobber, as NAME_MEMORY_BARRIER expands to) after
    every ``every`` (BARRIER_STORES) stores of a function. gcc's value numbering looks, for
    each store, through the stores before it for one of the same value (up to a thousand
    alias queries each), and dead-store elimination through the ones after it: a regressor's
    thousands of stores to ``res`` took most of gcc -O2's time on it (Baxter's regressor,
    4,693 stores: 6.1 s of gcc, 2.1 s with a barrier every 64; docs/performance.md). A
    barrier moves no value and orders nothing but memory, which the stores already are: the
    same operations, and the same numbers."""
    every = BARRIER_STORES if every is None else max(1, every)
    out, stores = [], 0
    for line in text.splitlines(keepends=True):
        out.append(line)
        if line.startswith("}"):
            stores = 0
        elif _STORE.match(line):
            stores += 1
            if stores % every == 0:
                out.append(f"  {barrier};\n")
    return "".join(out)


def _declarations(real: str, names: list[str]) -> list[str]:
    """Declarations of ``names``, twelve a line as CasADi writes them."""
    return [f"  {real} {', '.join(names[i:i + 12])};\n" for i in range(0, len(names), 12)]


def _index(var: str) -> int:
    return int(var[1:])


def rewrite(text: str, size: int | None = None, distance: int | None = None
            ) -> Rewritten | None:
    """``text``, the definition of one expression function as NAME.c holds it (its
    signature comment through its closing brace), rewritten as the module says: values read
    more than ``distance`` (SPILL_DISTANCE) statements after their last write or load go
    through ``w``, and a function of more than ``size`` (PIECE_OPERATIONS) statements is cut
    into pieces of at most about that many. None where nothing would change, or ``text`` is
    not as CasADi and ``codegen.casadi_c`` write it (it is then compiled as it is)."""
    size = PIECE_OPERATIONS if size is None else max(1, size)
    distance = SPILL_DISTANCE if distance is None else max(1, distance)
    head = _HEAD.match(text)
    if head is None or not text.endswith("\n}\n"):
        return None
    lines = text[head.end():-3].split("\n")
    first = 0
    while first < len(lines) and _DECLARATION.fullmatch(lines[first]):
        first += 1
    if lines[-1:] != ["  return 0;"]:
        return None
    body = lines[first:-1]
    statements = _statements(body)
    if not statements:
        return None
    n = len(statements)
    count = -(-n // size)
    bounds = _cuts(_live_counts(statements), n, count) if count > 1 else [0]

    # each value (the statement that computes it) and the statements that read it
    uses: dict[int, list[int]] = {}
    current: dict[str, int] = {}
    for i, (target, reads) in enumerate(statements):
        for v in reads:
            if v not in current:  # read before any statement writes it
                return None
            uses[current[v]].append(i)
        if target is not None:
            current[target] = i
            uses[i] = []

    def piece(i: int) -> int:
        return bisect.bisect_right(bounds, i) - 1

    # values through w: read far from where they are computed, or in a later piece; a slot
    # each, reused once its value is dead (the intervals coloured greedily)
    slot: dict[int, int] = {}
    free: list[int] = []
    busy: list[tuple[int, int]] = []
    slots = 0
    for i in sorted(uses):
        readers = uses[i]
        while busy and busy[0][0] < i:
            heapq.heappush(free, heapq.heappop(busy)[1])
        if readers and (readers[-1] - i > distance or piece(readers[-1]) != piece(i)):
            if free:
                slot[i] = heapq.heappop(free)
            else:
                slot[i], slots = slots, slots + 1
            heapq.heappush(busy, (readers[-1], slot[i]))
    if not slot and count == 1:
        return None

    name, real, attr = head.group("name"), head.group("real"), head.group("attr")
    current.clear()
    last: dict[str, int] = {}  # variable -> statement where it was last written or loaded
    codes: list[list[str]] = []
    used: list[set[str]] = []
    for j in range(count):
        start, end = bounds[j], bounds[j + 1] if j + 1 < count else n
        code: list[str] = []
        names: set[str] = set()
        for i in range(start, end):
            target, reads = statements[i]
            for v in reads:
                d = current[v]
                if d in slot and (i - last[v] > distance or last[v] < start):
                    code.append(f"  {v}=w[{slot[d]}];\n")
                    last[v] = i
            code.append(body[i] + "\n")
            names.update(reads)
            if target is not None:
                names.add(target)
                current[target] = last[target] = i
                if i in slot:
                    code.append(f"  w[{slot[i]}]={target};\n")
        codes.append(code)
        used.append(names)

    work = f"volatile {real} w[{max(slots, 1)}]; /* values read far from where they are computed */"
    if count == 1:
        function = "".join([head.group("comment"),
                            f"{attr} int {name}(const {real}** arg, {real}** res) {{\n",
                            *(ln + "\n" for ln in lines[:first]),
                            f"  {work}\n", *codes[0], "  return 0;\n}\n"])
        return Rewritten(function, (), ())
    pieces = tuple(f"{name}_piece{j + 1}" for j in range(count))
    definitions = []
    for j, code in enumerate(codes):
        start, end = bounds[j], bounds[j + 1] if j + 1 < count else n
        text_ = "".join(code)
        unused = [p for p in ("arg", "res", "w") if not re.search(rf"\b{p}\[", text_)]
        definitions.append("".join([
            f"/* {name}, piece {j + 1} of {count}: its statements {start + 1} to {end} of "
            f"{n} (ctcgen.bindings.pieces) */\n",
            f"{attr} int {pieces[j]}(const {real}** arg, {real}** res, volatile {real}* w) {{\n",
            *_declarations(real, sorted(used[j], key=_index)), text_,
            *(f"  (void){p};\n" for p in unused), "  return 0;\n}\n"]))
    calls = "".join(f"  {p}(arg, res, w);\n" for p in pieces[:-1])
    function = (f"{head.group('comment')}{attr} int {name}(const {real}** arg, {real}** res) {{\n"
                f"  {work}\n{calls}  return {pieces[-1]}(arg, res, w);\n}}\n")
    return Rewritten(function, pieces, tuple(definitions))


__all__ = ["BARRIER_STORES", "PIECE_OPERATIONS", "SPILL_DISTANCE", "Rewritten", "rewrite",
           "with_barriers"]
