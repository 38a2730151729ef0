"""The MJCF reader (ctcgen.description.mjcf) against MuJoCo itself.

The description read from an MJCF file must have MuJoCo's dynamics: its numeric
reference (Newton-Euler, ctcgen.model.reference) and one compiled build agree with
MuJoCo's mj_fullM (armature included), qfrc_bias (C qd + G) and the damping force at
the same state to rtol 1e-9; q is MuJoCo's qpos (a joint's ref folded into the origin).
tests/fixtures/mjcf/arm.xml exercises includes, defaults and childclass, degrees, a
joint off the body origin with a ref, a body with two joints, inertia from geoms and an
explicit rotated one; the refusals are one line each, exit 2, nothing written.
"""
from __future__ import annotations

import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

from ctcgen.core.errors import DescriptionError
from ctcgen.description import load_description

from helpers import numbers_only_cflags, require, run_cli

mujoco = require("mujoco")

ROOT = Path(__file__).resolve().parents[2]
FIXTURES = ROOT / "tests" / "fixtures" / "mjcf"
ARM = FIXTURES / "arm.xml"
RTOL = 1e-9
sys.path.insert(0, str(ROOT / "bench"))
import mjcf_sweep as sweep  # noqa: E402 -- the sweep's comparison, shared


def _load(path: Path, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the "ignored" lines (tested below)
        return load_description(path, **kw)


def _agree(desc, model, terms, n: int = 6) -> None:
    q, qd = sweep.states(desc, n)
    want = sweep.mujoco_terms(model, q, qd)
    got = terms(q, qd)
    for key in got:
        assert sweep.relative(got[key], want[key]) <= RTOL, key


def test_arm_reference_agrees_with_mujoco() -> None:
    desc = _load(ARM)
    model = mujoco.MjModel.from_xml_path(str(ARM))
    names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in range(model.njnt)]
    assert desc.joint_names == tuple(names) == ("shoulder", "elbow", "extend")
    # the compiled fields, one to one: armature, damping, frictionloss, range, gravity
    for j, joint in enumerate(desc.actuated):
        assert joint.armature == model.dof_armature[j] == 0.02
        assert joint.viscous == model.dof_damping[j] and joint.coulomb == 0.1
    assert desc.actuated[2].viscous == 0.4  # the slide joint's own damping over the class's
    assert (desc.actuated[0].lower, desc.actuated[0].upper) == tuple(model.jnt_range[0])
    assert desc.gravity == (0.3, 0.0, -9.7)
    # effort limits: |gear| x ctrlrange x gain; the smaller end of the force range x gear
    assert [j.effort for j in desc.actuated] == [50.0, 20.0, np.inf]
    # shoulder's ref (10 degrees) and pos off the origin; elbow+extend: one body, a chain
    assert [lk.name for lk in desc.links if lk.mass == 0] == ["upper/shoulder", "fore/elbow"]
    _agree(desc, model, lambda q, qd: sweep.reference_terms(desc, q, qd))


def test_gymnasium_models_agree_with_mujoco() -> None:
    """Two of the sweep's models: gymnasium's reacher (a target on two slide joints
    beside the arm) and inverted_double_pendulum (<option gravity="1e-5 0 -9.81">)."""
    require("gymnasium")
    assets = sweep.package_dir("gymnasium", "envs/mujoco/assets")
    for name in ("reacher.xml", "inverted_double_pendulum.xml"):
        desc = _load(assets / name)
        model = mujoco.MjModel.from_xml_path(str(assets / name))
        assert desc.nq == model.nv
        _agree(desc, model, lambda q, qd, d=desc: sweep.reference_terms(d, q, qd))


def test_inverted_pendulum_agrees_with_pinocchio() -> None:
    """Pinocchio's MJCF parser, where it reads the model as MuJoCo does (a slide and a
    hinge; the sweep lists the models where it reads other masses or gravity)."""
    require("gymnasium")
    require("pinocchio")
    path = sweep.package_dir("gymnasium", "envs/mujoco/assets") / "inverted_pendulum.xml"
    desc = _load(path)
    q, qd = sweep.states(desc, 6)
    got = sweep.reference_terms(desc, q, qd)
    want, why = sweep.pinocchio_terms(path, desc, q, qd)
    assert want is not None, why
    assert sweep.relative(got["M"], want["M"]) <= RTOL  # armature included by crba
    assert sweep.relative(got["bias"], want["bias"]) <= RTOL


def test_arm_kernels_agree_with_mujoco(tmp_path, monkeypatch) -> None:
    """The one compiled build: the kernels, not only the reference, are MuJoCo's (the
    functions compared, ``build --functions``: the numbers of a whole build, bit for bit)."""
    import ctcgen
    from ctcgen.bindings.kernel import load_kernel

    monkeypatch.setenv("CTCGEN_CFLAGS", numbers_only_cflags("mjcf_arm"))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ctcgen.build(ARM, tmp_path / "out", quiet=True, resources=False,
                     functions=("mass_matrix", "nonlinear_effects", "friction_force"))
    kernel = load_kernel(tmp_path / "out")
    desc, model = _load(ARM), mujoco.MjModel.from_xml_path(str(ARM))
    _agree(desc, model, lambda q, qd: {
        "M": kernel.mass_matrix(q),
        "bias": kernel.nonlinear_effects(q, qd) + kernel.friction_force(qd),
        "damping": -np.array([j.viscous for j in desc.actuated]) * qd})


def test_ignored_is_said_once_each(recwarn) -> None:
    load_description(ARM)
    lines = [str(w.message) for w in recwarn]
    assert any("actuator 'p_extend': not a motor on one joint" in ln and "arm.xml:28" in ln
               for ln in lines), lines
    assert any("3 geoms" in ln for ln in lines), lines


def test_import_keeps_armature_and_friction(tmp_path, capsys) -> None:
    code, err = run_cli(capsys, "import", str(ARM), "-o", str(tmp_path / "arm.yaml"))
    assert code == 0, err
    back = _load(tmp_path / "arm.yaml")
    assert back.normalised() == _load(ARM).normalised()
    code, err = run_cli(capsys, "export-urdf", str(ARM), "-o", str(tmp_path / "arm.urdf"))
    assert code == 0, err
    urdf = (tmp_path / "arm.urdf").read_text()
    assert urdf.count('<dynamics damping="0.3" friction="0.1"') == 2
    assert urdf.count("armature 0.02") == 3


@pytest.mark.parametrize("name, place, expect", [
    ("free_joint.xml", "free_joint.xml:4:7: joint 'root'", "a free joint (6 dof) in body "
     "'torso'"),
    ("coupled_tendon.xml", "coupled_tendon.xml:13:5: tendon 'coupling'",
     "the tendon couples joints (an actuator drives it)"),
    ("joint_equality.xml", "joint_equality.xml:13:5: equality 'mirror'",
     "pass --mimic independent"),
    ("broken.xml", "broken.xml:7:1: (xml)", "malformed XML"),
    ("missing_include.xml", "missing_include.xml:2:1: <include>",
     "Error opening file 'no_such_file.xml'"),
])
def test_refusals_are_one_line(name, place, expect, tmp_path, capsys) -> None:
    out = tmp_path / "out"
    code, err = run_cli(capsys, "build", "-q", str(FIXTURES / "bad" / name), "-o", str(out))
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and place in lines[0] and expect in lines[0], err
    assert not out.exists()


def test_couplings_with_mimic_independent() -> None:
    """A joint equality and a fixed tendon are MuJoCo's mimic joints: dropped with
    --mimic independent (each joint its own), said in one line each."""
    for name, said, joints in (
            ("joint_equality.xml", "equality 'mirror': a joint coupling; with --mimic", ("l", "r")),
            ("coupled_tendon.xml", "tendon 'coupling': a joint coupling", ("j1", "j2"))):
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            desc = load_description(FIXTURES / "bad" / name, mimic="independent")
        assert desc.joint_names == joints
        assert sum(said in str(w.message) for w in caught) == 1, caught


def test_without_mujoco_one_line(monkeypatch) -> None:
    from ctcgen.description import mjcf

    monkeypatch.setattr(mjcf, "_mujoco", lambda: None)
    with pytest.raises(DescriptionError) as exc:
        _load(ARM)
    assert str(exc.value).endswith("reading MJCF needs the mujoco package, which is not "
                                   "installed; pip install 'ctcgen[mjcf]' (or pip install "
                                   "mujoco)"), exc.value


def test_standard_input_includes_are_relative_to_the_folder(monkeypatch, tmp_path) -> None:
    """``-``: the model has no folder; its includes are found from the current one."""
    import io

    from ctcgen.description import formats

    text = ARM.read_text()
    monkeypatch.setattr(formats, "_STDIN", {})
    monkeypatch.setattr(sys, "stdin", io.TextIOWrapper(io.BytesIO(text.encode())))
    monkeypatch.chdir(tmp_path)
    with pytest.raises(DescriptionError) as exc:
        _load("-")
    assert str(exc.value).startswith("<stdin>:7:1: <include>: MuJoCo: Error opening file "
                                     "'arm_defaults.xml'; from standard input"), exc.value
    monkeypatch.chdir(FIXTURES)  # standard input was read once: the same text, from here
    assert _load("-").normalised() == _load(ARM).normalised()


_MESH = """<mujoco model="meshy"><asset><mesh name="shell" file="gone.stl"/></asset>
<worldbody><body name="link"><joint name="j" axis="0 1 0"/>{inertial}
<geom type="mesh" mesh="shell"/></body></worldbody></mujoco>"""


def test_missing_mesh(tmp_path) -> None:
    """A missing mesh file is fine when the body's inertia does not come from it."""
    path = tmp_path / "meshy.xml"
    path.write_text(_MESH.format(inertial='<inertial pos="0 0 -0.1" mass="2" '
                                          'diaginertia="0.1 0.1 0.1"/>'))
    assert _load(path).link("link").mass == 2.0
    path.write_text(_MESH.format(inertial=""))
    with pytest.raises(DescriptionError) as exc:
        _load(path)
    assert "meshy.xml:1:" in str(exc.value)
    assert "mesh file 'gone.stl' is missing and body 'link' takes its inertia from it" in \
        str(exc.value)
