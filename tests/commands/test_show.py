"""``ctcgen show``: textbook closed forms for small robots, a short useful answer for
large ones, every printed entry equal to the model, roundoff dropped (and nothing
else), zero entries counted, ``--digits``."""
from __future__ import annotations

import dataclasses
import re

import numpy as np
import pytest
import sympy as sp

from ctcgen.cli import main
from ctcgen.commands.show import (
    DROP,
    SYMPY_MAX_NQ,
    canonical,
    entry_scales,
    joint_bounds,
    show_lines,
    term_bound,
)
from ctcgen.commands.verify import relative_error, sample_states
from ctcgen.description import load_description
from ctcgen.description.robot import RobotDescription
from ctcgen.model.reference import NumericReference

ENTRY = re.compile(r"^(M|C|G|u_f)\[(\d+)(?:,(\d+))?\] = (.*)$")
SUMMARY = re.compile(r"^# (M|C|G|u_f): (?:(\d+) of (\d+) (?:entries|joints) shown|0 for all "
                     r"(\d+) (?:entries|joints))")
ZEROS = re.compile(r"; (\d+) (?:is|are) 0(?: \(([^)]*)\))?")


def _show(capsys: pytest.CaptureFixture[str], *args: str) -> list[str]:
    assert main(["show", *args, "-q"]) == 0
    return capsys.readouterr().out.splitlines()


def _entries(lines: list[str]) -> dict[str, str]:
    return {f"{m[1]}[{m[2]}{',' + m[3] if m[3] else ''}]": m[4]
            for m in map(ENTRY.match, lines) if m}


def _index(key: str) -> tuple[str, tuple[int, ...]]:
    label, index = key[:-1].split("[")
    return label, tuple(int(i) for i in index.split(","))


def _parse(desc: RobotDescription, text: str) -> tuple[sp.Expr, list[sp.Symbol]]:
    """A printed entry read back (our own output, with SymPy's parser, never user
    text), and the symbols q0.., qd0.. in order."""
    n = desc.nq
    names = {f"q{i}": sp.Symbol(f"q{i}", real=True) for i in range(n)}
    names.update({f"qd{i}": sp.Symbol(f"qd{i}", real=True) for i in range(n)})
    syms = [names[f"q{i}"] for i in range(n)] + [names[f"qd{i}"] for i in range(n)]
    return sp.parse_expr(text, local_dict=names), syms


def _model(desc: RobotDescription) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray]:
    ref = NumericReference(desc)
    s = sample_states(desc, 20, seed=21)
    q, qd = s["q"], s["qd"]
    return ({"M": ref.mass_matrix(q), "C": ref.coriolis_matrix(q, qd),
             "G": ref.gravity_vector(q), "u_f": ref.friction_force(qd)}, q, qd)


def _agree_with_the_model(desc: RobotDescription, entries: dict[str, str]) -> None:
    """Every printed entry equals the numeric reference at random states within the
    joint limits to 1e-9 of the matrix's largest entry."""
    want, q, qd = _model(desc)
    for key, text in entries.items():
        label, idx = _index(key)
        e, syms = _parse(desc, text)
        f = sp.lambdify(syms, e, "numpy")
        got = np.array([float(f(*qi, *qdi)) for qi, qdi in zip(q, qd)])
        w = want[label][(slice(None), *idx)]
        scale = np.max(np.abs(want[label]))
        assert np.max(np.abs(got - w)) <= 1e-9 * scale, (key, text)


def _summaries(lines: list[str]) -> dict[str, tuple[int, int, list[str]]]:
    """label -> (entries shown, entries, the zero entries named) of its summary line."""
    out = {}
    for line in lines:
        m = SUMMARY.match(line)
        if not m:
            continue
        if m[4]:
            total = int(m[4])
            out[m[1]] = (0, total, [f"{m[1]}[{k}]" for k in range(total)])
            continue
        z = ZEROS.search(line)
        named = z[2].split(", ") if z and z[2] else []
        out[m[1]] = (int(m[2]), int(m[3]), named)
    return out


def test_double_pendulum_in_textbook_form(capsys: pytest.CaptureFixture[str]) -> None:
    lines = _show(capsys, "examples/double_pendulum.yaml")
    entries = _entries(lines)
    desc = load_description("examples/double_pendulum.yaml")
    lower = desc.link("lower")
    h = lower.mass * abs(desc.joints[1].xyz[2]) * abs(lower.com[2])  # m2 l1 lc2 = 0.08
    assert entries["C[0,0]"] == f"-{h:.6g}*qd1*sin(q1)"
    assert entries["C[0,1]"] == f"-{h:.6g}*(qd0 + qd1)*sin(q1)"
    assert entries["C[1,0]"] == f"{h:.6g}*qd0*sin(q1)"
    assert "C[1,1]" not in entries  # 0: counted, not listed
    assert any(ln.startswith("# C: 3 of 4 entries shown; 1 is 0 (C[1,1])") for ln in lines)
    assert all("q0" not in entries[f"C[{i},{j}]"] for i, j in ((0, 0), (0, 1), (1, 0)))
    assert entries["M[0,0]"] == f"{2 * h:.6g}*cos(q1) + 0.326"
    assert entries["M[1,1]"] == "0.0426667"
    assert entries["G[1]"] == "1.5696*sin(q0 + q1)"
    assert entries["u_f[0]"] == "-(0.05*qd0 + 0.02*sign(qd0))"
    assert len([ln for ln in lines if not ln.startswith("#")]) == 4 + 3 + 2 + 2  # one per line
    assert "closed form: SymPy Lagrangian" in "\n".join(lines)
    assert f"terms below {DROP:g} of their entry's scale" in "\n".join(lines)


def _check_counts(lines: list[str], entries: dict[str, str], nq: int) -> list[str]:
    """Every entry is printed, or counted in its matrix's summary line; returns the
    entries named as 0."""
    summaries = _summaries(lines)
    zeros = []
    for label, size in (("M", nq * nq), ("C", nq * nq), ("G", nq), ("u_f", nq)):
        printed = sum(k.startswith(f"{label}[") for k in entries)
        shown, total, named = summaries.get(label, (size, size, []))
        assert total == size and shown == printed, label
        assert not set(named) & set(entries)
        zeros += named
    return zeros


@pytest.mark.parametrize("name", ["pendulum", "double_pendulum", "arm3", "hand"])
def test_printed_entries_equal_the_model(capsys: pytest.CaptureFixture[str], name: str) -> None:
    path = f"examples/{name}.yaml"
    lines = _show(capsys, path, "--digits", "17")
    entries = _entries(lines)
    nq = load_description(path).nq
    assert sum(k.startswith("u_f") for k in entries) == nq  # the examples have friction
    zeros = _check_counts(lines, entries, nq)
    if nq <= SYMPY_MAX_NQ:  # every entry, small robots: printed or named as 0
        assert len(entries) + len(zeros) == 2 * nq * nq + 2 * nq
    else:
        assert all(sum(k.startswith(f"{lb}[") for k in entries) > 0 for lb in "MCG")
    _agree_with_the_model(load_description(path), entries)


def _urdf(rel: str, mimic: str = "reject") -> RobotDescription:
    from helpers import robots_dir

    return load_description(robots_dir() / rel, mimic=mimic)


# Arms the tests did not name before: the Kinova's URDF writes pi/2 as 1.57079632679
# (4.9e-12 rad off), which left "+ 1.51564e-13" in M[3,4] and "6.97974e-16*cos(2*q5)" in
# C[4,4] before roundoff was dropped relative to the entry's scale.
ARMS = {"kinova": "kinova_description/robots/kinova.urdf",
        "z1": "z1_description/urdf/z1.urdf"}


@pytest.mark.parametrize("arm", sorted(ARMS))
def test_a_real_arm_prints_no_roundoff_and_agrees_with_the_model(arm: str) -> None:
    desc = _urdf(ARMS[arm])
    lines = show_lines(desc, digits=17)
    text = "\n".join(lines)
    entries = _entries(lines)
    nq = desc.nq
    zeros = _check_counts(lines, entries, nq)
    assert entries and any(k.startswith("M[") for k in entries)
    # dropping removed only roundoff: the printed entries are the model's to 1e-9
    _agree_with_the_model(desc, entries)
    # ... and every printed term is at least DROP times its entry's scale
    scales, bounds = entry_scales(desc), joint_bounds(desc)
    for key, value in entries.items():
        label, idx = _index(key)
        if label == "u_f":
            continue
        tiny = DROP * scales.of(label, *idx)
        for term in sp.Add.make_args(sp.expand(_parse(desc, value)[0])):
            assert term_bound(term, bounds) >= tiny, (key, term)
    # the entries counted as 0 are 0 in the model (to roundoff)
    want, _, _ = _model(desc)
    for key in zeros:
        label, idx = _index(key)
        w = want[label][(slice(None), *idx)]
        assert np.max(np.abs(w)) <= 1e-12 * np.max(np.abs(want[label])), key
    if arm == "kinova":  # no friction in its URDF: counted
        assert f"# u_f: 0 for all {nq} joints" in text and "u_f[" not in text
        assert "e-13" not in text and "e-16" not in text
        assert re.search(r"^C\[4,4\] = 9\.47721\d*e-05\*qd5\*sin\(2\*q5\)$", text, re.MULTILINE)


def test_a_small_genuine_inertia_is_kept() -> None:
    """The lower link of the double pendulum made 3e10 times lighter: M[1,1] is 1.5e-11
    of M[0,0], below the roundoff threshold relative to the matrix, but physics: its
    entries keep their terms, because each entry is compared with its own scale. What
    the light link adds to the heavy joint's own entries (the cos(q1) of M[0,0], C[0,0])
    is below 1e-10 of theirs, and is dropped, as the rule says."""
    desc = load_description("examples/double_pendulum.yaml")
    k = 3e-11
    links = tuple(dataclasses.replace(lk, mass=lk.mass * k,
                                      inertia=tuple(k * x for x in lk.inertia))
                  if lk.name == "lower" else lk for lk in desc.links)
    light = dataclasses.replace(desc, links=links)
    lines = show_lines(light, digits=17)
    entries = _entries(lines)
    M = NumericReference(light).mass_matrix(np.zeros((1, 2)))[0]
    assert M[1, 1] / M[0, 0] < 2e-11
    assert sorted(entries) == sorted(["M[0,0]", "M[0,1]", "M[1,0]", "M[1,1]", "C[0,1]",
                                      "C[1,0]", "G[0]", "G[1]", "u_f[0]", "u_f[1]"])
    assert any(ln.startswith("# C: 2 of 4 entries shown; 2 are 0 (C[0,0], C[1,1])")
               for ln in lines)
    assert "cos(q1)" in entries["M[0,1]"] and "sin(q1)" in entries["C[1,0]"]
    assert "q1" not in entries["M[0,0]"] and "sin(q0 + q1)" in entries["G[1]"]
    assert relative_error(np.array([[float(entries["M[1,1]"])]]),
                          np.array([[M[1, 1]]])) <= 1e-15
    _agree_with_the_model(light, entries)
    # the heavy joint's entries, as they would print before any dropping
    want, _, _ = _model(light)
    assert np.max(np.abs(want["C"][:, 0, 0])) > 0


def test_canonical_form_drops_roundoff_and_uses_identities() -> None:
    q0, q1 = sp.symbols("q0 q1", real=True)
    e = 0.3 * sp.sin(q1) ** 2 + 0.3 * sp.cos(q1) ** 2 + 1e-18 * q0
    assert canonical(e).is_Number and float(canonical(e)) == 0.3
    e = sp.sin(q0) * sp.cos(q1) + sp.cos(q0) * sp.sin(q1)
    assert canonical(e) == sp.sin(q0 + q1)
    e = 0.3 * sp.cos(q1) + 1e-9 * sp.sin(q0)  # small, not roundoff: kept
    c = canonical(e)
    assert c.has(sp.sin(q0)) and c.has(sp.cos(q1)) and len(sp.Add.make_args(c)) == 2


def test_term_bound() -> None:
    q0, q1, qd0 = sp.symbols("q0 q1 qd0", real=True)
    bounds = {q0: 2.0, qd0: 1.0}
    assert term_bound(-3 * q0 ** 2 * sp.sin(q1) * sp.cos(q0 + q1) * qd0, bounds) == 12.0
    assert term_bound(sp.Float(-0.5), bounds) == 0.5
    assert term_bound(q1 * sp.sin(q0), bounds) == float("inf")  # q1 unbounded
    assert term_bound(sp.sin(q0) / q0, bounds) == float("inf")


def test_large_robot_gives_a_short_useful_output(capsys: pytest.CaptureFixture[str]) -> None:
    """The 9-joint Panda: minutes and megabytes before show counted operations per
    entry (CPU time: bench/show_time.py)."""
    from helpers import URDFS, robots_dir

    rel, mimic = URDFS["panda"]
    urdf = robots_dir() / rel
    out = "\n".join(_show(capsys, str(urdf), "--mimic", mimic))
    assert len(out.encode()) < 8000, len(out)
    assert "no SymPy closed form: 9 joints > 2" in out
    assert re.search(r"#   mass_matrix +M +9x9 +\d+\n", out)
    assert re.search(r"# C: \d+ of 81 entries shown(; \d+ are 0[^;]*)?; \d+ take \d+ to \d+ "
                     r"operations each", out)
    entries = _entries(out.splitlines())
    assert sum(k.startswith("u_f") for k in entries) == 9  # the URDF's damping
    desc = load_description(urdf, mimic=mimic)
    M0 = NumericReference(desc).mass_matrix(np.zeros((1, 9)))[0]
    finger = float(entries["M[7,7]"])  # the gripper finger's own mass: a constant
    assert relative_error(np.array([[finger]]), np.array([[M0[7, 7]]])) <= 1e-5


@pytest.mark.parametrize("robot", ["double_pendulum", "arm3"])
def test_show_reads_the_build_plan(robot: str, monkeypatch: pytest.MonkeyPatch,
                                   capsys: pytest.CaptureFixture[str]) -> None:
    """With a build of the description (the committed generated/ROBOT, whose manifest is
    its plan serialised), show evaluates its scales at the plan's recorded states and
    prints the plan's base parameters: it draws no states of its own
    (verify.sample_states is not called), and it does not derive the base map again.
    Its output is the same lines as without a build, where it draws what a build draws.
    double_pendulum takes the SymPy route, arm3 the kernels'."""
    import json

    import ctcgen.codegen.plan as plan
    import ctcgen.commands.verify as verify
    from ctcgen.commands.show import base_parameter_lines, plan_sample
    from ctcgen.model.recursive import RecursiveFormulation

    from helpers import ROOT

    desc = load_description(ROOT / "examples" / f"{robot}.yaml")
    manifest = json.loads((ROOT / "generated" / robot / "manifest.json").read_text())
    assert manifest["source_sha256"] == desc.sha256  # the plan of this very description
    without_build = show_lines(desc), base_parameter_lines(desc)

    def refused(*args: object, **kwargs: object) -> None:
        raise AssertionError("show re-derived what the plan holds")

    draws: list[object] = []
    real_draw = plan.draw

    def counted(*args: object, **kwargs: object) -> plan.Sample:
        draws.append(args)
        return real_draw(*args, **kwargs)  # type: ignore[arg-type]

    monkeypatch.setattr(verify, "sample_states", refused)
    monkeypatch.setattr(RecursiveFormulation, "base_parameters", refused)
    monkeypatch.setattr(plan, "draw", counted)
    sample = plan_sample(desc, manifest)
    assert len(draws) == 1  # Sample.from_manifest: the recorded box, counts and seeds
    assert sample.manifest() == manifest["sample"]
    np.testing.assert_array_equal(sample.q, real_draw(desc).q)  # the build's states
    with_build = show_lines(desc, manifest=manifest), base_parameter_lines(desc,
                                                                           manifest=manifest)
    assert with_build == without_build
    assert with_build[1][0].startswith(f"{desc.name}: NP = {13 * desc.nq} dynamic parameters")
    # the CLI finds the build under generated/ by itself (run from the project root)
    monkeypatch.chdir(ROOT)
    assert main(["show", f"examples/{robot}.yaml", "--base-parameters", "-q"]) == 0
    assert capsys.readouterr().out.splitlines() == with_build[1]
