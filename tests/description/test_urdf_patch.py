"""``ctcgen identify --patch``: identified parameters written into the user's own URDF
(ctcgen.description.urdf_patch). The patched file is compared with the original outside
the changed ``<inertial>`` and ``<dynamics>`` elements (cut out by regular expressions
here, not by the module's parser), byte for byte, and reloaded with its overlay: its
dynamic parameters pi are the identified description's."""
from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import numpy as np
import pytest

from ctcgen.core.errors import UsageError
from ctcgen.description import load_description
from ctcgen.description.robot import RobotDescription
from ctcgen.description.urdf_patch import overlay_text, patch_urdf
from ctcgen.model.recursive import RecursiveFormulation

from helpers import URDFS, require, robot_data

#: A URDF written the way people write them: declaration, comments everywhere, single
#: quotes, tabs, a mesh visual, <ros2_control>, an inertial frame rotated by rpy, a link
#: without <inertial> (fixed to the forearm), a joint without <dynamics> and one with
#: damping only.
HAND_WRITTEN = """<?xml version="1.0"?>
<!-- my arm: do not lose this comment -->
<robot name='arm'>
  <link name="base"/>
  <link name="upper">   <!-- upper arm -->
    <visual><geometry><mesh filename="package://arm/meshes/upper.stl" scale="1 1 1"/>
    </geometry></visual>
    <inertial>
      <origin xyz="0 0 0.2"   rpy="0.3 -0.2 0.5"/>
      <mass value='2.0'/>
      <!-- from CAD -->
      <inertia ixx="0.02" ixy="0" ixz="0"
               iyy="0.02" iyz="0" izz="0.005"/>
    </inertial>
  </link>
  <link name="fore">
ONE_LINER
  </link>
  <link name="tool">
    <visual><geometry><box size="0.05 0.05 0.05"/></geometry></visual>
  </link>
  <joint name="shoulder" type="revolute">
    <parent link="base"/><child link="upper"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2" upper="2" effort="50" velocity="3"/>
  </joint>
  <joint name="elbow" type="revolute">
    <origin xyz="0 0 0.4"/>
    <parent link="upper"/><child link="fore"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2" upper="2" effort="30" velocity="3"/>
    <dynamics damping="0.5"/>
  </joint>
  <joint name="mount" type="fixed">
    <origin xyz="0 0 0.3"/>
    <parent link="fore"/><child link="tool"/>
  </joint>
  <ros2_control name="arm" type="system">
    <hardware><plugin>mock_components/GenericSystem</plugin></hardware>
    <joint name="shoulder"><command_interface name="effort"/></joint>
  </ros2_control>
</robot>
""".replace("ONE_LINER", '\t<inertial><mass value="1.0"/><inertia ixx="0.01" ixy="0" ixz="0" '
            'iyy="0.01" iyz="0" izz="0.002"/></inertial>')


def _identified(desc: RobotDescription, rng: np.random.Generator, *,
                massless: str | None = None, massive: str | None = None) -> RobotDescription:
    """``desc`` with every moving link's mass, COM and inertia changed (a rotated,
    scaled inertia: still physical), every joint's friction and armature; ``massless``
    loses its body, ``massive`` (massless before) gets one."""
    links = []
    for lk in desc.links:
        if lk.name == massless:
            links.append(dataclasses.replace(lk, mass=0.0, com=(0.0, 0.0, 0.0),
                                             inertia=(0.0,) * 6))
            continue
        if lk.mass == 0 and lk.name != massive:
            links.append(lk)
            continue
        mass = (lk.mass or 0.5) * rng.uniform(0.8, 1.2)
        com = tuple(float(c) for c in np.array(lk.com) + rng.uniform(-0.01, 0.01, 3))
        A = np.linalg.qr(rng.normal(size=(3, 3)))[0]
        base = lk.inertia_matrix() if lk.mass else np.diag([1e-3, 2e-3, 2.5e-3])
        inertia = A @ (base * rng.uniform(1.0, 1.3) + np.diag([1e-4, 2e-4, 2.5e-4])) @ A.T
        links.append(dataclasses.replace(lk, mass=float(mass), com=com, inertia=(
            inertia[0, 0], inertia[1, 1], inertia[2, 2], inertia[0, 1], inertia[0, 2],
            inertia[1, 2])))
    joints = [j if j.type == "fixed" else dataclasses.replace(
        j, viscous=float(rng.uniform(0.1, 1)), coulomb=float(rng.uniform(0.05, 0.5)),
        armature=float(rng.uniform(0.01, 0.1))) for j in desc.joints]
    return dataclasses.replace(desc, links=tuple(links), joints=tuple(joints))


def _outside(text: str, links: list[str], joints: list[str]) -> str:
    """``text`` less the <inertial> of ``links`` and the <dynamics> of ``joints`` (each
    with the blanks and line break before it)."""
    for kind, names, inner in (("link", links, r"\s*<inertial\b.*?</inertial>"),
                               ("joint", joints, r"\s*<dynamics\b[^>]*?/>")):
        for name in names:
            m = re.search(rf"<{kind}\s+name=[\"']{re.escape(name)}[\"'][^>]*?(/>|>.*?</{kind}>)",
                          text, re.DOTALL)
            assert m, name
            body = re.sub(inner, "", m.group(0), flags=re.DOTALL)
            text = text[:m.start()] + body + text[m.end():]
    return text


def _pi(desc: RobotDescription) -> np.ndarray:
    return RecursiveFormulation.of(desc).parameters()


def _check(tmp_path: Path, text: str, original: RobotDescription,
           identified: RobotDescription, mimic: str = "reject") -> str:
    patched, changed = patch_urdf(text, "robot.urdf", identified)
    out = tmp_path / "robot.identified.urdf"
    out.write_text(patched)
    overlay = tmp_path / "robot.identified.ctcgen.yaml"
    overlay.write_text(overlay_text(identified, "identified"))
    back = load_description(out, overlay=overlay, mimic=mimic)
    want = _pi(identified)
    np.testing.assert_allclose(_pi(back), want, rtol=1e-12, atol=1e-15 * np.max(np.abs(want)))
    assert [j.armature for j in back.actuated] == [j.armature for j in identified.actuated]
    links = [lk.name for lk in original.links]
    joints = [j.name for j in original.joints if j.type != "fixed"]
    assert set(changed) <= set(links) | set(joints)
    assert _outside(patched, links, joints) == _outside(text, links, joints)
    return patched


def test_hand_written_urdf_is_patched_in_place(tmp_path: Path) -> None:
    src = tmp_path / "arm.urdf"
    src.write_text(HAND_WRITTEN)
    original = load_description(src)
    identified = _identified(original, np.random.default_rng(1), massive="tool")
    patched = _check(tmp_path, HAND_WRITTEN, original, identified)
    # the formatting of the edited elements is kept too: quotes, line breaks, comments
    assert "<mass value='" in patched and "<!-- from CAD -->" in patched
    assert '<origin xyz="' in patched and 'rpy="0.3 -0.2 0.5"' in patched
    assert re.search(r'\n\t<inertial><origin xyz="[^"]+" rpy="0 0 0"/><mass value="[^"]+"/>'
                     r'<inertia [^>]+/></inertial>\n', patched)  # the one-liner stays one
    # the elbow's <dynamics> gained friction; the shoulder got a <dynamics>
    assert re.search(r'<dynamics damping="[^"]+" friction="[^"]+"/>\n  </joint>', patched)
    # a link that became massless loses its <inertial>, and reloads massless
    lost = _identified(original, np.random.default_rng(2), massless="fore")
    text = _check(tmp_path, HAND_WRITTEN, original, lost)
    assert "\t<inertial>" not in text
    # unchanged values: the file comes back as it was
    same, changed = patch_urdf(HAND_WRITTEN, "arm.urdf", original)
    assert same == HAND_WRITTEN and changed == ()
    # values are compared with the file's, not with a description an overlay changed:
    # armature alone (the overlay's business) leaves the file as it is, friction does not
    armature = dataclasses.replace(original, joints=tuple(
        dataclasses.replace(j, armature=0.3) for j in original.joints))
    assert patch_urdf(HAND_WRITTEN, "arm.urdf", armature) == (HAND_WRITTEN, ())
    rubbing = dataclasses.replace(original, joints=tuple(
        dataclasses.replace(j, coulomb=0.25) if j.name == "shoulder" else j
        for j in original.joints))
    text, changed = patch_urdf(HAND_WRITTEN, "arm.urdf", rubbing)
    assert changed == ("shoulder",) and '<dynamics damping="0.0" friction="0.25"/>' in text


def test_crlf_and_real_urdfs_keep_every_other_byte(tmp_path: Path) -> None:
    crlf = HAND_WRITTEN.replace("\n", "\r\n")
    src = tmp_path / "crlf.urdf"
    src.write_bytes(crlf.encode())
    original = load_description(src)
    patched = _check(tmp_path, crlf, original,
                     _identified(original, np.random.default_rng(3), massive="tool"))
    assert "\n" not in patched.replace("\r\n", "")
    for name in ("ur5", "panda"):
        rel, mimic = URDFS[name]
        path = robot_data(rel)
        text = path.read_text()
        original = load_description(path, mimic=mimic)
        _check(tmp_path, text, original,
               _identified(original, np.random.default_rng(4)), mimic=mimic)


def test_patch_refuses_another_robot_s_file(tmp_path: Path) -> None:
    src = tmp_path / "arm.urdf"
    src.write_text(HAND_WRITTEN)
    original = load_description(src)
    identified = _identified(original, np.random.default_rng(1))
    other = HAND_WRITTEN.replace('name="elbow"', 'name="hand"')
    with pytest.raises(UsageError, match=r"other.urdf: has no joint 'elbow' of the "
                                         r"description 'arm'; --patch the URDF"):
        patch_urdf(other, "other.urdf", identified)
    dtd = HAND_WRITTEN.replace("<robot", '<!DOCTYPE robot [<!ENTITY x "1">]>\n<robot', 1)
    with pytest.raises(UsageError, match="DTD or entity"):
        patch_urdf(dtd, "dtd.urdf", identified)
    with pytest.raises(UsageError, match=r"bad.urdf:\d+:\d+: not well-formed XML"):
        patch_urdf(HAND_WRITTEN.replace("</robot>", ""), "bad.urdf", identified)


def test_cli_identify_patch_writes_the_urdf_and_its_overlay(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """``ctcgen identify ROBOT.urdf --data LOG --patch ROBOT.urdf -o OUT.urdf``: OUT plus
    its overlay load to the same dynamic parameters as the YAML that identify writes
    without --patch, and OUT is the user's file outside the changed elements."""
    require("cvxpy")
    from ctcgen.cli import main
    from ctcgen.commands.logs import write_log
    from ctcgen.model.reference import rnea

    from helpers import ROOT

    urdf = ROOT / "examples" / "rrbot.urdf"
    desc = load_description(urdf)
    true = _identified(desc, np.random.default_rng(6))
    t = np.arange(0.0, 8.0, 2e-3)
    w = 2 * np.pi * 0.25 * np.arange(1, 5)
    amp = np.array([[0.6, 0.3, 0.2, 0.1], [0.4, -0.3, 0.2, -0.1]])
    q = np.column_stack([np.sin(np.outer(t, w)) @ a for a in amp]) + np.array([0.0, 0.3])
    qd = np.column_stack([np.cos(np.outer(t, w)) @ (a * w) for a in amp])
    qdd = np.column_stack([-np.sin(np.outer(t, w)) @ (a * w * w) for a in amp])
    log = tmp_path / "log.csv"
    write_log(log, desc.joint_names, t, q, rnea(true, q, qd, qdd), qd, qdd)
    out, yaml = tmp_path / "rrbot.identified.urdf", tmp_path / "rrbot.identified.yaml"
    args = ["identify", str(urdf), "--data", str(log), "-q"]
    assert main([*args, "--patch", str(urdf), "-o", str(out)]) == 0, capsys.readouterr().err
    assert main([*args, "-o", str(yaml)]) == 0, capsys.readouterr().err
    overlay = tmp_path / "rrbot.identified.ctcgen.yaml"
    assert overlay.read_text().startswith("# Identified by ctcgen")
    back = load_description(out, overlay=overlay)
    want = _pi(load_description(yaml))
    np.testing.assert_allclose(_pi(back), want, rtol=1e-12, atol=1e-15 * np.max(np.abs(want)))
    form = RecursiveFormulation.of(true)
    base = form.base_parameters()
    found = base.to_base(_pi(back))
    truth = base.to_base(form.parameters())
    assert np.max(np.abs(found - truth) / np.maximum(np.abs(truth), 1e-3)) < 1e-4
    links = [lk.name for lk in desc.links]
    joints = [j.name for j in desc.joints if j.type != "fixed"]
    assert _outside(out.read_text(), links, joints) == _outside(urdf.read_text(), links, joints)
    # a rerun overwrites its own output; a file ctcgen did not write is kept
    assert main([*args, "--patch", str(urdf), "-o", str(out)]) == 0
    mine = tmp_path / "mine.urdf"
    mine.write_text("<robot/>\n")
    assert main([*args, "--patch", str(urdf), "-o", str(mine)]) == 2
    assert "was not written by ctcgen identify --patch" in capsys.readouterr().err
    assert mine.read_text() == "<robot/>\n"
    assert main([*args, "--patch", str(urdf), "-o", str(urdf)]) == 2
    assert "-o is the input file" in capsys.readouterr().err
