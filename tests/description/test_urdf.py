"""URDF input: mapping, bad files, lossless import, export, fixed-joint merging."""
from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from ctcgen.cli import main
from ctcgen.core.errors import DescriptionError
from ctcgen.description import RobotDescription, load_description, parse_description, to_yaml
from ctcgen.description.robot import IgnoredWarning
from ctcgen.description.urdf import to_urdf, urdf_nodes

from helpers import CPU_GUARD_S, ROOT, cpu_seconds, robot_data

BAD = ROOT / "tests" / "fixtures" / "bad_urdf"

# fixture -> the one-line message `ctcgen check` must print (path relative to the root);
# line:col is the element's "<", or the attribute's first letter where one attribute is at fault
EXPECTED = {
    "malformed": "malformed.urdf:3:3: (xml): malformed XML: mismatched tag",
    "entity_bomb": "entity_bomb.urdf:2:1: (xml): EntitiesForbidden: DTDs and entities are not "
                   "allowed in a robot description",
    "external_entity": "external_entity.urdf:2:1: (xml): EntitiesForbidden",
    "floating": "floating.urdf:4:3: joint 'free': a floating joint is not actuated",
    "planar": "planar.urdf:4:3: joint 'slide': a planar joint is not actuated",
    "mimic": "mimic.urdf:6:3: joint 'finger2': mimics joint 'finger1': computed-torque control "
             "needs every joint actuated independently; remove the <mimic>, or pass --mimic "
             "independent",
    "massless_end": "massless_end.urdf:6:3: joint 'j2': joint 'j2' moves no mass or inertia, so "
                    "the mass matrix is singular",
    "bad_joint_type": "bad_joint_type.urdf:4:19: joint 'j'.type: type 'hinge': a URDF joint is "
                      "one of revolute, continuous, prismatic, fixed, floating, planar",
    "unknown_parent": "unknown_parent.urdf:4:43: joint 'j'.parent: unknown link 'aa'; did you "
                      "mean 'a'?",
    "missing_child": "missing_child.urdf:4:3: joint 'j': no <child link=\"...\"/>",
    "negative_mass": "negative_mass.urdf:3:34: link 'b'.mass: must be >= 0, got -1",
    "not_a_number": "not_a_number.urdf:3:34: link 'b'.mass.value: 'heavy' is not a number",
    "no_joint": "no_joint.urdf:2:1: (urdf): the URDF has no <joint>: there is nothing to "
                "actuate",
    "not_robot": "not_robot.urdf:1:1: (format): this is an XML document with the root element "
                 "<model>, which ctcgen does not read; ctcgen reads a URDF (<robot>)",
    "axis_two_numbers": "axis_two_numbers.urdf:5:59: joint 'j'.axis.xyz: '0 1' is not three "
                        "numbers",
    "inertia_missing_izz": "inertia_missing_izz.urdf:4:5: link 'b'.inertia: <inertia> has no izz",
    "unnamed_link": "unnamed_link.urdf:3:3: <link>: a <link> without a name",
    "late_error": "late_error.urdf:36:7: joint 'elbow'.limit.effort: 'strong' is not a number",
    "python_float_forms": "python_float_forms.urdf:3:54: link 'b'.inertia.ixx: '1_0' is not a "
                          "number",
}


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_bad_urdf_is_reported(name: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                              capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.chdir(ROOT)
    path = f"tests/fixtures/bad_urdf/{name}.urdf"
    start = cpu_seconds()
    assert main(["check", path]) == 2
    assert cpu_seconds() - start < CPU_GUARD_S  # a hang guard for the bombs
    err = capsys.readouterr().err
    assert f"tests/fixtures/bad_urdf/{EXPECTED[name]}" in err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert main(["build", path, "-o", str(tmp_path / "out"), "-q"]) == 2
    assert not (tmp_path / "out").exists()


def test_fixture_list_is_complete() -> None:
    assert sorted(p.stem for p in BAD.glob("*.urdf")) == sorted(EXPECTED)


NUISANCE = ROOT / "tests" / "fixtures" / "nuisance_urdf"


@pytest.mark.parametrize("name", sorted(p.stem for p in NUISANCE.glob("*.urdf")
                                        if p.stem != "clean"))
def test_content_without_dynamics_is_ignored(name: str) -> None:
    """Visuals, collisions, materials, meshes, simulator and controller tags: the file
    loads to exactly the clean file's description (so its kernels are the same)."""
    clean = load_description(NUISANCE / "clean.urdf")
    desc = load_description(NUISANCE / f"{name}.urdf")
    assert desc.sha256 == clean.sha256
    assert (desc.joint_names, desc.links) == (clean.joint_names, clean.links)


def test_nuisance_fixtures_cover_the_issue() -> None:
    names = {p.stem for p in NUISANCE.glob("*.urdf")}
    assert {"visual_mesh_missing", "mesh_without_filename", "collision", "material_global",
            "material_inline", "texture_without_file", "material_without_colour",
            "material_undefined", "gazebo", "transmission", "ros2_control", "safety_controller",
            "calibration", "unknown_element", "unknown_attribute",
            "transmission_old_style"} <= names  # the PR2's WristTransmission


def test_nuisances_build_kernels_equal_to_the_clean_file(tmp_path: Path,
                                                         monkeypatch: pytest.MonkeyPatch) -> None:
    """All nuisances in one file (late_error's robot, with its error fixed), built and
    compiled: every kernel equals the clean file's at random states. Both compile at -O0
    in C99 (the same IEEE results as the default flags, helpers.numbers_only_cflags)."""
    import ctcgen

    monkeypatch.setenv("CTCGEN_CFLAGS", "-O0 -std=c99")
    text = (BAD / "late_error.urdf").read_text().replace('effort="strong"', 'effort="20"')
    (tmp_path / "all.urdf").write_text(text)
    assert load_description(tmp_path / "all.urdf").sha256 == \
        load_description(NUISANCE / "clean.urdf").sha256
    ctcgen.build(tmp_path / "all.urdf", tmp_path / "all", quiet=True, resources=False)
    ctcgen.build(NUISANCE / "clean.urdf", tmp_path / "clean", quiet=True, resources=False)
    a, b = ctcgen.load(tmp_path / "all"), ctcgen.load(tmp_path / "clean")
    rng = np.random.default_rng(3)
    q, qd, qdd = (rng.uniform(-2, 2, (20, 2)) for _ in range(3))
    np.testing.assert_array_equal(a.mass_matrix(q), b.mass_matrix(q))
    np.testing.assert_array_equal(a.inverse_dynamics(q, qd, qdd), b.inverse_dynamics(q, qd, qdd))


def test_positions_point_at_the_attribute_after_nuisances(tmp_path: Path,
                                                          monkeypatch: pytest.MonkeyPatch) -> None:
    """Several messages at once, each with its own line:col, past multi-line visuals."""
    text = (BAD / "late_error.urdf").read_text()
    text = text.replace('<mass value="1.2"/>', '<mass value="-1.2"/>')
    text = text.replace('<axis xyz="0 1 0"/>', '<axis xyz="0 1 0 0"/>')
    with pytest.raises(DescriptionError) as exc:
        urdf_nodes(text, "x.urdf")
    lines = {str(p).split(": ")[0] + ": " + str(p).split(": ")[1] for p in exc.value.problems}
    assert lines == {"x.urdf:34:90: joint 'elbow'.axis.xyz",
                     "x.urdf:36:7: joint 'elbow'.limit.effort"}
    text = text.replace('effort="strong"', 'effort="20"').replace("0 1 0 0", "0 1 0")
    monkeypatch.chdir(tmp_path)
    Path("x.urdf").write_text(text)
    with pytest.raises(DescriptionError, match=r"^x\.urdf:16:59: link 'upper'\.mass: must be >= 0"):
        load_description("x.urdf")


def test_mimic_independent_builds_each_joint(tmp_path: Path) -> None:
    desc = load_description(BAD / "mimic.urdf", mimic="independent")
    assert desc.joint_names == ("finger1", "finger2")
    assert desc.actuated[1].axis == (0.0, -1.0, 0.0)


def _panda_urdf() -> Path:
    return robot_data("panda_description/urdf/panda.urdf")


@pytest.mark.parametrize("mimic", ["reject", "independent"])
def test_a_fixed_joints_mimic_is_ignored_and_said_so(mimic: str, tmp_path: Path,
                                                     monkeypatch: pytest.MonkeyPatch,
                                                     capsys: pytest.CaptureFixture[str]) -> None:
    """A Panda with its fingers made rigid (type="fixed", the <mimic> left in): its
    mimic has no effect, so the robot loads as the same URDF without the tag (7 joints),
    and `ctcgen check` says, at the tag, that it is ignored."""
    text = _panda_urdf().read_text()
    fixed = re.sub(r'(<joint name="panda_finger_joint[12]" type=)"prismatic"', r'\1"fixed"', text)
    assert fixed.count('type="fixed"') == text.count('type="fixed"') + 2
    monkeypatch.chdir(tmp_path)
    Path("rigid.urdf").write_text(fixed)
    Path("plain.urdf").write_text(re.sub(r"<mimic [^>]*/>", "", fixed))
    with pytest.warns(IgnoredWarning) as caught:
        desc = load_description("rigid.urdf", mimic=mimic)
    assert desc.normalised() == load_description("plain.urdf").normalised()
    assert desc.nq == 7 and "panda_finger_joint2" not in desc.joint_names
    line = next(i for i, ln in enumerate(fixed.splitlines(), 1) if "<mimic" in ln)
    col = fixed.splitlines()[line - 1].index("<mimic") + 1
    want = (f"rigid.urdf:{line}:{col}: joint 'panda_finger_joint2'.mimic: a fixed joint's "
            "<mimic> (of joint 'panda_finger_joint1') has no effect; ignored")
    assert [str(w.message) for w in caught] == [want]
    capsys.readouterr()
    assert main(["check", "rigid.urdf", "--mimic", mimic]) == 0
    err = capsys.readouterr().err
    assert err.splitlines() == [f"warning: {want}"], err
    # a moving joint's <mimic> is still refused (or made independent)
    moving = fixed.replace('<joint name="panda_finger_joint2" type="fixed"',
                           '<joint name="panda_finger_joint2" type="prismatic"')
    Path("moving.urdf").write_text(moving)
    if mimic == "reject":
        with pytest.raises(DescriptionError, match="mimics joint 'panda_finger_joint1'"):
            load_description("moving.urdf")
    else:
        assert load_description("moving.urdf", mimic=mimic).nq == 8


def test_urdf_mapping() -> None:
    desc = load_description(ROOT / "examples" / "rrbot.urdf")
    assert desc.root == "world" and desc.name == "rrbot"
    shoulder, elbow = desc.actuated
    assert shoulder.type == "revolute"  # continuous
    assert not np.isfinite(shoulder.lower) and shoulder.effort == 40.0
    assert (shoulder.viscous, shoulder.coulomb) == (0.2, 0.05)  # <dynamics damping friction>
    assert (elbow.lower, elbow.upper) == (-2.5, 2.5)
    upper = desc.link("upper")
    # the inertial rpy (yaw 0.3) rotates the inertia into the link frame
    c, s = np.cos(0.3), np.sin(0.3)
    R = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    np.testing.assert_allclose(upper.inertia_matrix(), R @ np.diag([0.0135, 0.0133, 0.0005]) @ R.T,
                               rtol=1e-15, atol=1e-18)
    assert [j.type for j in desc.joints] == ["fixed", "revolute", "revolute", "fixed"]


def test_export_then_import_round_trips() -> None:
    desc = load_description(ROOT / "examples" / "arm3.yaml")
    again = parse_description(to_yaml(desc), "arm3.yaml")
    assert again.sha256 == desc.sha256
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "arm3.urdf"
        path.write_text(to_urdf(desc))
        back = load_description(path)
    # URDF has no armature or controller section; everything else survives
    def strip(d: RobotDescription) -> list[tuple[object, ...]]:
        return [(j.name, j.type, j.parent, j.child, j.xyz, j.rpy, j.axis, j.viscous,
                 j.coulomb, j.effort, j.lower, j.upper) for j in d.joints]

    assert strip(back) == strip(desc)
    assert [(lk.name, lk.mass, lk.com, lk.inertia) for lk in back.links] == \
        [(lk.name, lk.mass, lk.com, lk.inertia) for lk in desc.links]


def test_fixed_joints_merge_with_composed_inertia(models) -> None:
    """The recursive kernels merge arm3's fixed tool into the forearm; the SymPy
    Lagrangian keeps it as a separate link. Both must give the same M, G and C."""
    from ctcgen.codegen.kernels import recursive_kernels
    from ctcgen.model.recursive import merged_bodies

    dyn = models("arm3")
    bodies = merged_bodies(dyn.desc)
    assert len(bodies) == 3 and bodies[2].mass == pytest.approx(0.7 + 0.3)
    rec = recursive_kernels(dyn.desc)
    from ctcgen.commands.verify import Reference, sample_states

    ref, s = Reference(dyn), sample_states(dyn, 20)
    for i in range(20):
        q, qd = s["q"][i], s["qd"][i]
        np.testing.assert_allclose(np.array(rec.evaluate("mass_matrix", q)).T,
                                   ref.mass_matrix(q[None])[0], rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(np.array(rec.evaluate("gravity_vector", q)).ravel(),
                                   ref.gravity_vector(q[None])[0], rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(np.array(rec.evaluate("coriolis_matrix", q, qd)).T,
                                   ref.coriolis_matrix(q[None], qd[None])[0], rtol=1e-12,
                                   atol=1e-14)


def test_build_from_urdf_and_verify(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                    capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.chdir(ROOT)
    assert main(["verify", "examples/rrbot.urdf", "-o", str(tmp_path / "rrbot"), "-q",
                 "-n", "200"]) == 0
    assert "verify: ok" in capsys.readouterr().out


def test_world_link_must_not_carry_mass(tmp_path: Path) -> None:
    path = tmp_path / "w.urdf"
    path.write_text('<robot name="w"><link name="world"><inertial><mass value="1"/>'
                    '<inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial></link>'
                    '<link name="a"><inertial><mass value="1"/><inertia ixx="1" iyy="1" izz="1" '
                    'ixy="0" ixz="0" iyz="0"/></inertial></link><joint name="j" type="revolute">'
                    '<parent link="world"/><child link="a"/><axis xyz="0 0 1"/></joint></robot>')
    with pytest.raises(DescriptionError, match="the world link carries mass"):
        load_description(path)
