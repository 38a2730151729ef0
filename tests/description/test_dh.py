"""ctcgen.description.dh: the ``dh:`` form of the description (docs/dh.md).

- The Robotics Toolbox's DH models (standard: Puma 560, Stanford with its prismatic
  joint, TwoLink with a turned base and gravity; modified: Panda with its tool) written
  as ``dh:`` tables give the toolbox's ``inertia``, ``coriolis``, ``gravload``,
  ``friction`` and ``rne`` to 1e-9 (normwise relative), through ctcgen's numeric
  Newton-Euler reference of the converted description (the kernels are checked against
  that reference by verify); examples/puma560_dh.yaml too.
- Without the toolbox: a two-row table in each convention against the DH frame equations
  written out here (potential energy V(q) = -sum m g . p_com, G = dV/dq by complex step).
- export-urdf of a DH description reads back to the same M (less the armature, which
  URDF has no place for), C, G (with the table's gravity, which URDF has no place for
  either) and friction.
- Bad tables (tests/fixtures/bad_dh): one located line per problem, exit 2, nothing built.
"""
from __future__ import annotations

import dataclasses
import math
import warnings
from pathlib import Path

import numpy as np
import pytest

from ctcgen.description.dh import rpy_of
from ctcgen.description.loader import load_description
from ctcgen.description.robot import InertiaWarning
from ctcgen.description.yaml_format import parse_description
from ctcgen.model.reference import NumericReference

from helpers import (
    ROOT,
    RTOL,
    check_fixture_folder,
    check_located_errors,
    fixture_header,
    require,
    run_cli,
)

BAD = Path("tests/fixtures/bad_dh")  # relative to ROOT, as the messages print it
FIXTURES = sorted((ROOT / BAD).glob("*.yaml"))
STATES = 4


def _err(got: np.ndarray, want: np.ndarray) -> float:
    """The largest normwise relative error over the states (axis 0)."""
    axes = tuple(range(1, want.ndim))
    scale = np.maximum(np.linalg.norm(want, axis=axes), 1e-300)
    return float(np.max(np.linalg.norm(got - want, axis=axes) / scale))


def _states(nq: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    return tuple(rng.uniform(-1.5, 1.5, (STATES, nq)) for _ in range(3))  # type: ignore[return-value]


def _ctcgen(desc, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> dict[str, np.ndarray]:  # type: ignore[no-untyped-def]
    ref = NumericReference(desc)
    M, C = ref.mass_matrix(q), ref.coriolis_matrix(q, qd)
    G, F = ref.gravity_vector(q), ref.friction_force(qd)
    rne = np.einsum("nij,nj->ni", M, qdd) + np.einsum("nij,nj->ni", C, qd) + G - F
    return {"M": M, "C": C, "G": G, "friction": F, "rne": rne}


@pytest.fixture(scope="module")
def rtb():  # type: ignore[no-untyped-def]
    return require("roboticstoolbox")


@pytest.mark.filterwarnings("ignore::ctcgen.description.robot.InertiaWarning")
@pytest.mark.parametrize("model", ["Puma560", "Stanford", "TwoLink", "Panda"])
def test_toolbox_models_give_the_toolbox_dynamics(rtb, model: str) -> None:  # type: ignore[no-untyped-def]
    """(Puma 560's and Stanford's published inertias break the triangle inequality: the
    warning is ctcgen's, the data the toolbox's.)"""
    from dh_toolbox import dh_yaml, symmetric, toolbox_dynamics

    robot = symmetric(getattr(rtb.models.DH, model)())
    desc = parse_description(dh_yaml(robot, model.lower()), f"{model}.yaml")
    assert desc.nq == robot.n
    q, qd, qdd = _states(robot.n, seed=len(model))
    want = toolbox_dynamics(robot, q, qd, qdd)
    got = _ctcgen(desc, q, qd, qdd)
    for key in ("M", "C", "G", "friction", "rne"):
        if np.any(want[key]):
            assert _err(got[key], want[key]) < RTOL, key
        else:
            assert not np.any(got[key]), key


def test_puma560_example_is_the_toolbox_puma(rtb) -> None:  # type: ignore[no-untyped-def]
    """examples/puma560_dh.yaml, typed from the datasheet values (pi/2, Jm*G**2, ...),
    against the stock toolbox model (Coulomb friction made symmetric; link 1's added mass
    lies on joint 1's axis, where it changes nothing)."""
    from dh_toolbox import symmetric, toolbox_dynamics

    stock = rtb.models.DH.Puma560()
    for link in stock.links:
        c = (abs(link.Tc[0]) + abs(link.Tc[1])) / 2
        link.Tc = [c, -c]
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        desc = load_description(ROOT / "examples" / "puma560_dh.yaml")
    # the published inertias of links 1 and 3 break the triangle inequality: said at the row
    assert [(w.category, str(w.message).split(": link")[0].split(": ")[-1]) for w in caught] \
        == [(InertiaWarning, "dh[0].inertia"), (InertiaWarning, "dh[2].inertia")]
    assert desc.joint_names == ("waist", "shoulder", "elbow", "wrist_roll", "wrist_bend",
                                "wrist_swivel")
    q, qd, qdd = _states(6, seed=7)
    got = _ctcgen(desc, q, qd, qdd)
    for robot in (stock, symmetric(stock)):
        want = toolbox_dynamics(robot, q, qd, qdd)
        for key in ("M", "C", "G", "friction", "rne"):
            assert _err(got[key], want[key]) < RTOL, key
    limits = [(j.lower, j.upper) for j in desc.actuated]
    np.testing.assert_allclose(limits, [tuple(lk.qlim) for lk in stock.links], rtol=1e-15)


# --------------------------------------------------------------- the frame equations

def _rx(a: complex) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1]], dtype=complex)


def _rz(t: complex) -> np.ndarray:
    c, s = np.cos(t), np.sin(t)
    return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]], dtype=complex)


def _tx(a: complex) -> np.ndarray:
    T = np.eye(4, dtype=complex)
    T[0, 3] = a
    return T


def _tz(d: complex) -> np.ndarray:
    T = np.eye(4, dtype=complex)
    T[2, 3] = d
    return T


ROWS = [  # a, alpha, d, theta, type, mass, com (in the row's DH frame)
    (0.3, 0.7, 0.2, 0.4, "revolute", 2.0, (0.1, -0.05, 0.02)),
    (0.25, -1.1, 0.15, -0.3, "prismatic", 1.5, (-0.04, 0.03, 0.06)),
    (0.1, math.pi / 2, 0.05, 0.2, "revolute", 0.7, (0.02, 0.01, -0.03)),
]


def _table(convention: str) -> str:
    rows = "\n".join(
        f"  - {{type: {t}, a: {a!r}, alpha: {al!r}, d: {d!r}, theta: {th!r}, mass: {m!r}, "
        f"com: [{', '.join(map(repr, c))}], inertia: {{ixx: 0.01, iyy: 0.02, izz: 0.015}}}}"
        for a, al, d, th, t, m, c in ROWS)
    return (f"name: rows\nconvention: {convention}\ngravity: [0.3, -0.2, -9.81]\n"
            f"base: {{xyz: [0.1, 0.2, 0.3], rpy: [0.2, -0.1, 0.4]}}\ndh:\n{rows}\n")


def _potential(convention: str, q: np.ndarray) -> complex:
    g = np.array([0.3, -0.2, -9.81])
    base = np.eye(4, dtype=complex)
    base[:3, 3] = (0.1, 0.2, 0.3)
    r, p, y = 0.2, -0.1, 0.4
    Ry = np.array([[math.cos(p), 0, math.sin(p)], [0, 1, 0], [-math.sin(p), 0, math.cos(p)]])
    base[:3, :3] = _rz(y)[:3, :3] @ Ry @ _rx(r)[:3, :3]
    T, V = base, 0.0 + 0.0j
    for (a, al, d, th, kind, m, c), qi in zip(ROWS, q):
        theta, dd = (th + qi, d) if kind == "revolute" else (th, d + qi)
        A = _rz(theta) @ _tz(dd) @ _tx(a) @ _rx(al) if convention == "standard" else \
            _rx(al) @ _tx(a) @ _rz(theta) @ _tz(dd)
        T = T @ A
        V -= m * g @ (T[:3, :3] @ np.array(c) + T[:3, 3])
    return V


@pytest.mark.parametrize("convention", ["standard", "modified"])
def test_frames_follow_the_dh_equations(convention: str) -> None:
    """G = dV/dq of the potential energy written from the frame equations themselves
    (complex step: exact to rounding), for a table whose every column is non-zero, a
    prismatic row, a turned base and a tilted gravity."""
    desc = parse_description(_table(convention), "rows.yaml")
    ref = NumericReference(desc)
    q = np.array([[0.3, 0.12, -0.7], [-1.1, -0.05, 2.0]])
    h = 1e-30
    for qi in q:
        dV = np.array([_potential(convention, qi + 1j * h * e).imag / h for e in np.eye(3)])
        np.testing.assert_allclose(ref.gravity_vector(qi)[0], dV, rtol=RTOL,
                                   atol=RTOL * np.abs(dV).max())


def test_rpy_of_inverts_urdf_rpy() -> None:
    from ctcgen.core.spatial import rpy_matrix

    for rpy in [(0.3, -0.4, 1.2), (0.0, math.pi / 2, 0.0), (0.7, math.pi / 2, 0.0),
                (-0.2, -math.pi / 2, 0.0), (math.pi, 0.0, -math.pi / 2)]:
        np.testing.assert_allclose(rpy_matrix(rpy_of(rpy_matrix(rpy))), rpy_matrix(rpy),
                                   atol=1e-15)


def test_flip_turns_the_joint_the_other_way() -> None:
    text = _table("standard")
    flipped = text.replace("{type: revolute, a: 0.3,", "{type: revolute, flip: true, a: 0.3,")
    a, b = (NumericReference(parse_description(t, "rows.yaml")) for t in (text, flipped))
    q = np.array([0.3, 0.12, -0.7])
    mirrored = q * np.array([-1.0, 1.0, 1.0])
    np.testing.assert_allclose(b.gravity_vector(q)[0], a.gravity_vector(mirrored)[0]
                               * np.array([-1.0, 1.0, 1.0]), rtol=1e-12)


# --------------------------------------------------------------- the URDF round trip

def test_export_urdf_reads_back_to_the_same_dynamics(tmp_path: Path,
                                                     capsys: pytest.CaptureFixture[str]) -> None:
    src = tmp_path / "rows.yaml"
    tool = "tool: {xyz: [0, 0.02, 0.1], rpy: [0, 0, 0.3]}\n"
    text = _table("standard").replace("dh:\n", tool + "dh:\n")
    text = text.replace("mass: 1.5,", "mass: 1.5, armature: 0.02, friction: {viscous: 0.3, "
                        "coulomb: 0.1},")
    src.write_text(text)
    urdf = tmp_path / "rows.urdf"
    code, err = run_cli(capsys, "export-urdf", str(src), "-o", str(urdf))
    assert code == 0, err
    dh, back = load_description(src), load_description(urdf)
    assert back.gravity == (0.0, 0.0, -9.81)  # URDF has no gravity: the table's is given back
    back = dataclasses.replace(back, gravity=dh.gravity)
    assert [lk.name for lk in back.links] == [lk.name for lk in dh.links] == \
        ["base", "link1", "link2", "link3", "flange", "tool"]
    q, qd, _ = _states(3, seed=3)
    a, b = NumericReference(dh), NumericReference(back)
    armature = np.diag([j.armature for j in dh.actuated])
    assert armature[1, 1] == 0.02
    np.testing.assert_allclose(b.mass_matrix(q) + armature, a.mass_matrix(q), rtol=RTOL,
                               atol=0)
    np.testing.assert_allclose(b.coriolis_matrix(q, qd), a.coriolis_matrix(q, qd), rtol=RTOL,
                               atol=RTOL * np.abs(a.coriolis_matrix(q, qd)).max())
    np.testing.assert_allclose(b.gravity_vector(q), a.gravity_vector(q), rtol=RTOL, atol=0)
    np.testing.assert_array_equal(b.friction_force(qd), a.friction_force(qd))


def test_an_overlay_sets_a_rows_joint(tmp_path: Path) -> None:
    overlay = tmp_path / "ov.yaml"
    overlay.write_text("joints:\n  joint2: {armature: 0.5, friction: {viscous: 0.25}}\n")
    src = tmp_path / "rows.yaml"
    src.write_text(_table("modified"))
    desc = load_description(src, overlay=overlay)
    j = desc.actuated[1]
    assert (j.name, j.type, j.armature, j.viscous) == ("joint2", "prismatic", 0.5, 0.25)


# --------------------------------------------------------------- bad tables

def test_every_bad_table_runs_and_adds_a_case() -> None:
    check_fixture_folder(BAD, FIXTURES)


@pytest.mark.parametrize("path", FIXTURES, ids=lambda p: p.stem)
def test_bad_tables_are_one_line_each_and_build_nothing(
        path: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str],
        monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(ROOT)
    expects, _ = fixture_header(path)
    rel = str(BAD / path.name)
    code, err = run_cli(capsys, "check", rel)
    assert code == 2, err
    check_located_errors(err, expects, rel)
    out = tmp_path / "out"
    code, err = run_cli(capsys, "build", rel, "-o", str(out), "-q")
    assert code == 2, err
    assert not out.exists()


def test_import_writes_the_table_as_links_and_joints(tmp_path: Path,
                                                     capsys: pytest.CaptureFixture[str]) -> None:
    src, out = tmp_path / "rows.yaml", tmp_path / "links.yaml"
    src.write_text(_table("standard"))
    code, err = run_cli(capsys, "import", str(src), "-o", str(out))
    assert code == 0, err
    assert "links:" in out.read_text() and "dh:" not in out.read_text()
    assert load_description(out).sha256 == load_description(src).sha256
