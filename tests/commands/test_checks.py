"""`check` accepts exactly what `build` builds (issue #12, section 6): robot names,
the positive-definiteness test of M, gains that overflow."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import ctcgen
from ctcgen.bindings.kernel import KernelError
from ctcgen.cli import main
from ctcgen.core.errors import DescriptionError
from ctcgen.description import load_description

from helpers import ROOT


def pendulum(name: str = "p", *, mass: float = 1.0, length: float = 0.5, inertia: float = 0.01,
             settling_time: str = "0.5") -> str:
    return f"""name: {name}
links:
  - name: rod
    mass: {mass!r}
    com: [0, 0, {-length!r}]
    inertia: {{ixx: {inertia!r}, iyy: {inertia!r}, izz: {inertia!r}}}
joints:
  - {{name: hinge, type: revolute, parent: world, child: rod, axis: [0, 1, 0]}}
controller: {{settling_time: {settling_time}}}
"""


@pytest.fixture(autouse=True)
def _numbers_only(monkeypatch: pytest.MonkeyPatch) -> None:
    """This module checks names, messages and numbers, not speed: its builds compile the
    extension at -O0 in C99 (the same IEEE results as the default flags, as
    helpers.numbers_only_cflags says; its robots have one or two joints, so the clones cost
    little at -O0). resources.json is still measured: that compile reads the robot's name.
    The default flags are conftest's ``built`` and tests/e2e/test_generated.py's."""
    monkeypatch.setenv("CTCGEN_CFLAGS", "-O0 -std=c99")


def write(tmp_path: Path, text: str, name: str = "robot.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


# --------------------------------------------------------------------------- names


@pytest.mark.parametrize("name", ["robot_", "my__robot", "Robot__v2_"])
def test_names_casadi_refuses_build_compile_and_load(name: str, tmp_path: Path) -> None:
    """CasADi refuses function names with __ or a trailing _: the internal names are
    derived safely, the public C names keep the robot's name."""
    src = write(tmp_path, pendulum(name))
    assert main(["check", str(src), "-q"]) == 0
    ctcgen.build(src, tmp_path / "out")
    k = ctcgen.load(tmp_path / "out")
    assert k.name == name
    assert (tmp_path / "out" / f"{name}.h").read_text().count(f"int {name}_mass_matrix(") == 1
    np.testing.assert_allclose(k.mass_matrix([0.3]), [[1.0 * 0.25 + 0.01]], rtol=1e-12)


@pytest.mark.parametrize("urdf_name, cleaned", [("robot-", "robot_"), ("Robot (v2)", "Robot__v2_"),
                                                ("-arm", "arm")])
def test_names_the_urdf_cleaner_makes_build(urdf_name: str, cleaned: str, tmp_path: Path) -> None:
    text = (ROOT / "examples" / "rrbot.urdf").read_text()
    src = write(tmp_path, text.replace('<robot name="rrbot">', f'<robot name="{urdf_name}">'),
                "r.urdf")
    assert load_description(src).name == cleaned
    ctcgen.build(src, tmp_path / "out")
    assert ctcgen.load(tmp_path / "out").mass_matrix([0.1, 0.2]).shape == (2, 2)


@pytest.mark.parametrize("name, why", [
    ("_", "starts with _"), ("__init__", "starts with _"), ("_arm", "starts with _"),
    ("math", "standard C header"), ("stdint", "standard C header"),
    ("limits", "standard C header"), ("Math", "standard C header"),
    ("numpy", "Python module"), ("ctcgen", "Python module"), ("sys", "Python module"),
    ("json", "Python module"), ("casadi", "Python module"), ("int", "reserved word")])
def test_names_that_would_shadow_or_break_are_refused_by_check_and_build(
        name: str, why: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    src = write(tmp_path, pendulum(name))
    for command in (["check", str(src)], ["build", str(src), "-o", str(tmp_path / "out")]):
        assert main(command) == 2
        err = capsys.readouterr().err
        assert f"{src}:1:7: name: {name!r}" in err and why in err and "choose another" in err
    assert not (tmp_path / "out").exists()


def test_a_urdf_named_like_a_header_is_renamed_by_an_overlay(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    text = (ROOT / "examples" / "rrbot.urdf").read_text()
    src = write(tmp_path, text.replace('<robot name="rrbot">', '<robot name="math">'), "m.urdf")
    assert main(["check", str(src)]) == 2
    assert "standard C header" in capsys.readouterr().err
    overlay = write(tmp_path, "name: math_arm\n", "m.ctcgen.yaml")
    ctcgen.build(src, tmp_path / "out", overlay=overlay)
    assert ctcgen.load(tmp_path / "out").name == "math_arm"
    header = (tmp_path / "out" / "math_arm.h").read_text()
    assert "#define MATH_ARM_NQ 2\n" in header and "int math_arm_mass_matrix(" in header


# --------------------------------------------------------------------------- M positive definite


def test_tiny_pendulum_passes_check_and_builds(tmp_path: Path) -> None:
    """1 mg at 0.5 mm: M = 2.5e-13 kg m^2, below the old absolute floor of 1e-12."""
    src = write(tmp_path, pendulum(mass=1e-6, length=5e-4, inertia=0.0))
    assert main(["check", str(src), "-q"]) == 0
    ctcgen.build(src, tmp_path / "out", resources=False)  # not read here
    k = ctcgen.load(tmp_path / "out")
    np.testing.assert_allclose(k.mass_matrix([0.0]), [[2.5e-13]], rtol=1e-12)
    assert np.isfinite(k.forward_dynamics([0.1], [0.0], [0.0])).all()


def test_light_link_beside_a_heavy_one_builds(tmp_path: Path) -> None:
    text = """name: mixed
links:
  - {name: heavy, mass: 100.0, com: [0, 0, -0.5], inertia: {ixx: 1.0, iyy: 1.0, izz: 1.0}}
  - {name: light, mass: 1.0e-9, com: [0, 0, -0.1],
     inertia: {ixx: 1.0e-12, iyy: 1.0e-12, izz: 1.0e-12}}
joints:
  - {name: j1, type: revolute, parent: world, child: heavy, axis: [0, 1, 0]}
  - {name: j2, type: revolute, parent: heavy, child: light, origin: {xyz: [0, 0, -1]},
     axis: [0, 1, 0]}
"""
    src = write(tmp_path, text)
    assert main(["check", str(src), "-q"]) == 0
    for formulation in ("recursive", "lagrangian"):
        ctcgen.build(src, tmp_path / formulation, formulation=formulation,
                     resources=False)  # not read here
        M = ctcgen.load(tmp_path / formulation).mass_matrix([0.2, 0.4])
        assert np.linalg.eigvalsh(M)[0] > 0


def test_singular_mass_matrix_refused_by_check_as_by_build(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """A point mass on the joint axis carries mass but no inertia about the axis: check
    said ok before, build refused it."""
    src = write(tmp_path, pendulum(length=0.0, inertia=0.0))
    for command in (["check", str(src)], ["build", str(src), "-o", str(tmp_path / "out")]):
        assert main(command) == 2
        err = capsys.readouterr().err
        assert "mass matrix is not positive definite" in err and "'hinge'" in err
    assert not (tmp_path / "out").exists()


# --------------------------------------------------------------------------- gains


@pytest.mark.parametrize("settling_time, where", [("1e-200", "controller.settling_time"),
                                                  ("1e-19", "controller.settling_time")])
def test_settling_time_whose_gains_overflow_is_refused(
        settling_time: str, where: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    src = write(tmp_path, pendulum(settling_time=settling_time))
    assert main(["check", str(src)]) == 2
    err = capsys.readouterr().err
    assert f"{src}:9:29: {where}: settling time" in err and "not finite" in err
    assert "at least 3.16e-19 s" in err


def test_settling_time_list_names_the_entry(tmp_path: Path) -> None:
    text = pendulum().replace("joints:", "  - {name: r2, mass: 1.0, com: [0, 0, -0.5]}\njoints:")
    text = text.replace("controller:", "  - {name: h1, type: revolute, parent: rod, child: r2, "
                                       "axis: [0, 1, 0]}\ncontroller:")
    text = text.replace("settling_time: 0.5", "settling_time: [0.5, 1e-30]")
    with pytest.raises(DescriptionError, match=r"controller.settling_time\[1\]: settling time "
                                               r"1e-30 s"):
        load_description(write(tmp_path, text))


def test_smallest_accepted_settling_time_gives_finite_gains(tmp_path: Path) -> None:
    src = write(tmp_path, pendulum(settling_time="4e-19"))
    ctcgen.build(src, tmp_path / "out", precision="float", resources=False)  # not read here
    k = ctcgen.load(tmp_path / "out")
    g = k.default_gains()
    assert np.isfinite(g.kp).all() and np.isfinite(g.kv).all()
    assert np.isfinite(k.computed_torque(g, [0.1], [0], [0], [0], [0])).all()


@pytest.mark.parametrize("precision, t_s", [("double", 1e-200), ("double", 1e-160),
                                            ("float", 1e-19)])
def test_gains_from_settling_time_refuses_overflowing_gains(
        precision: str, t_s: float, built) -> None:
    k = built("pendulum", precision)
    with pytest.raises(KernelError, match="gains overflow"):
        k.gains_from_settling_time(t_s)
    g = k.gains_from_settling_time(1.0)  # still fine
    assert math.isclose(float(g.kp[0]), 5.833921701917391 ** 2, rel_tol=1e-6)


def test_python_gains_refuse_overflow() -> None:
    with pytest.raises(ValueError, match="gains overflow"):
        ctcgen.gains(1e-200)
    assert np.isfinite(ctcgen.gains([1e-100, 1.0]).kp).all()
