"""``ctcgen show``: textbook closed forms for small robots, a short useful answer within
seconds for large ones, every printed entry equal to the model, ``--digits``."""
from __future__ import annotations

import re
import subprocess
import sys

import numpy as np
import pytest
import sympy as sp

from ctcgen.cli import main
from ctcgen.description import load_description
from ctcgen.reference import NumericReference
from ctcgen.show import SYMPY_MAX_NQ, canonical
from ctcgen.verify import relative_error, sample_states

from helpers import CPU_GUARD_S, KILL_TIMEOUT_S, ROOT, cpu_seconds

ENTRY = re.compile(r"^(M|C|G|u_f)\[(\d+)(?:,(\d+))?\] = (.*)$")


def _show(capsys: pytest.CaptureFixture[str], *args: str) -> list[str]:
    assert main(["show", *args, "-q"]) == 0
    return capsys.readouterr().out.splitlines()


def _entries(lines: list[str]) -> dict[str, str]:
    return {f"{m[1]}[{m[2]}{',' + m[3] if m[3] else ''}]": m[4]
            for m in map(ENTRY.match, lines) if m}


def _agree_with_the_model(path: str, entries: dict[str, str]) -> None:
    """Every printed entry, read back (our own output, with SymPy's parser), equals the
    numeric reference at random states."""
    desc = load_description(path)
    n = desc.nq
    ref = NumericReference(desc)
    s = sample_states(desc, 20, seed=21)
    q, qd = s["q"], s["qd"]
    want = {"M": ref.mass_matrix(q), "C": ref.coriolis_matrix(q, qd),
            "G": ref.gravity_vector(q), "u_f": ref.friction_force(qd)}
    names = {f"q{i}": sp.Symbol(f"q{i}", real=True) for i in range(n)}
    names.update({f"qd{i}": sp.Symbol(f"qd{i}", real=True) for i in range(n)})
    syms = [names[f"q{i}"] for i in range(n)] + [names[f"qd{i}"] for i in range(n)]
    for key, text in entries.items():
        label, index = key[:-1].split("[")
        idx = tuple(int(i) for i in index.split(","))
        f = sp.lambdify(syms, sp.parse_expr(text, local_dict=names), "numpy")
        got = np.array([float(f(*qi, *qdi)) for qi, qdi in zip(q, qd)])
        w = want[label][(slice(None), *idx)]
        scale = np.max(np.abs(want[label]))
        assert np.max(np.abs(got - w)) <= 1e-9 * scale, (key, text)


def test_double_pendulum_in_textbook_form(capsys: pytest.CaptureFixture[str]) -> None:
    lines = _show(capsys, "examples/double_pendulum.yaml")
    entries = _entries(lines)
    desc = load_description("examples/double_pendulum.yaml")
    lower = desc.link("lower")
    h = lower.mass * abs(desc.joints[1].xyz[2]) * abs(lower.com[2])  # m2 l1 lc2 = 0.08
    assert entries["C[0,0]"] == f"-{h:.6g}*qd1*sin(q1)"
    assert entries["C[0,1]"] == f"-{h:.6g}*(qd0 + qd1)*sin(q1)"
    assert entries["C[1,0]"] == f"{h:.6g}*qd0*sin(q1)"
    assert entries["C[1,1]"] == "0"
    assert all("q0" not in entries[f"C[{i},{j}]"] for i in range(2) for j in range(2))
    assert entries["M[0,0]"] == f"{2 * h:.6g}*cos(q1) + 0.326"
    assert entries["M[1,1]"] == "0.0426667"
    assert entries["G[1]"] == "1.5696*sin(q0 + q1)"
    assert entries["u_f[0]"] == "-(0.05*qd0 + 0.02*sign(qd0))"
    assert len([ln for ln in lines if not ln.startswith("#")]) == 4 + 4 + 2 + 2  # one per line
    assert "closed form: SymPy Lagrangian" in "\n".join(lines)


@pytest.mark.parametrize("name", ["pendulum", "double_pendulum", "arm3", "hand"])
def test_printed_entries_equal_the_model(capsys: pytest.CaptureFixture[str], name: str) -> None:
    path = f"examples/{name}.yaml"
    lines = _show(capsys, path, "--digits", "17")
    entries = _entries(lines)
    nq = load_description(path).nq
    assert sum(k.startswith("u_f") for k in entries) == nq
    if nq <= SYMPY_MAX_NQ:
        assert len(entries) == 2 * nq * nq + 2 * nq  # every entry, small robots
    else:  # the small ones; the summary lines count what is not listed
        for label, size in (("M", nq * nq), ("C", nq * nq), ("G", nq)):
            summary = next(ln for ln in lines if ln.startswith(f"# {label}: "))
            shown, total = map(int, re.match(r"# \w+: (\d+) of (\d+) entries shown",
                                              summary).groups())
            assert total == size
            assert shown == sum(k.startswith(f"{label}[") for k in entries) > 0
    _agree_with_the_model(path, entries)


def test_digits(capsys: pytest.CaptureFixture[str]) -> None:
    out = "\n".join(_show(capsys, "examples/double_pendulum.yaml", "--digits", "3"))
    assert "M[1,1] = 0.0427\n" in out and "0.0426667" not in out
    assert "numbers to 3 significant digits" in out
    out = "\n".join(_show(capsys, "examples/double_pendulum.yaml", "--digits", "12"))
    assert "M[1,1] = 0.0426666666667\n" in out
    assert main(["show", "examples/pendulum.yaml", "--digits", "0"]) == 2
    assert "--digits 0: give 1 to 17 significant digits" in capsys.readouterr().err


def test_latex(capsys: pytest.CaptureFixture[str]) -> None:
    out = "\n".join(_show(capsys, "examples/double_pendulum.yaml", "--latex"))
    assert r"C_{1,0} = 0.08 qd_{0} \sin{\left(q_{1} \right)}" in out
    assert r"u_{f,1} = " in out


def test_canonical_form_drops_roundoff_and_uses_identities() -> None:
    q0, q1 = sp.symbols("q0 q1", real=True)
    e = 0.3 * sp.sin(q1) ** 2 + 0.3 * sp.cos(q1) ** 2 + 1e-18 * q0
    assert canonical(e) == sp.Float(0.3)
    e = sp.sin(q0) * sp.cos(q1) + sp.cos(q0) * sp.sin(q1)
    assert canonical(e) == sp.sin(q0 + q1)


def test_large_robot_answers_in_seconds_with_a_short_useful_output(tmp_path) -> None:
    from test_pinocchio import URDFS, robots_dir

    rel, mimic = URDFS["panda"]
    urdf = robots_dir() / rel
    start = cpu_seconds()
    # A hang guard, not a benchmark: this took minutes and wrote megabytes before. The
    # child's CPU seconds are bounded (a busy machine does not stretch them); the
    # timeout only kills a genuine hang.
    run = subprocess.run([sys.executable, "-m", "ctcgen.cli", "show", str(urdf), "--mimic",
                          mimic, "-q"], capture_output=True, text=True, cwd=ROOT,
                         timeout=KILL_TIMEOUT_S)
    used = cpu_seconds() - start
    assert run.returncode == 0, run.stderr
    out = run.stdout
    assert len(out.encode()) < 8000, len(out)
    assert used < CPU_GUARD_S, f"show took {used:.1f} s of CPU"
    assert "no SymPy closed form: 9 joints > 2" in out
    assert re.search(r"#   mass_matrix +M +9x9 +\d+\n", out)
    assert re.search(r"# C: \d+ of 81 entries shown(, \d+ are 0 \(not listed\))?, the other "
                     r"\d+ take \d+ to \d+ operations each",
                     out)
    entries = _entries(out.splitlines())
    assert sum(k.startswith("u_f") for k in entries) == 9
    desc = load_description(urdf, mimic=mimic)
    M0 = NumericReference(desc).mass_matrix(np.zeros((1, 9)))[0]
    finger = float(entries["M[7,7]"])  # the gripper finger's own mass: a constant
    assert relative_error(np.array([[finger]]), np.array([[M0[7, 7]]])) <= 1e-5
