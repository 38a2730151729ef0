"""ctcgen check (ctcgen.cli.check): the joints it reports, what it read and ignored, and
the control-rate report."""
from __future__ import annotations

from pathlib import Path

import pytest

from ctcgen.cli import main

URDF = """<?xml version="1.0"?>
<robot name="one">
  <gazebo><plugin name="p"/></gazebo>
  <link name="base"/>
  <link name="rod">
    <visual><geometry><box size="1 1 1"/></geometry></visual>
    <inertial><origin xyz="0 0 -0.5"/><mass value="2"/>
      <inertia ixx="0.1" iyy="0.1" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><geometry><sphere radius="0.1"/></geometry></visual>
  </link>
  <joint name="hinge" type="revolute">
    <parent link="base"/><child link="rod"/><axis xyz="0 1 0"/>
    <limit effort="30" velocity="5" lower="-1" upper="2"/>
    <dynamics damping="0.5" friction="0.25"/>
    <safety_controller soft_lower_limit="-0.9"/>
  </joint>
</robot>
"""


SNAPPED = "read as exact (within 1e-10 of a multiple of pi/2, or of 0):"


def test_check_lists_the_angles_read_as_multiples_of_pi_over_2(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """pi/2 written to 12 digits is read as pi/2, pi to 12 digits as pi, a 1e-12 axis
    component as 0, each listed with file:line:col; 1.5708 and UR's 1.570796325 (1.8e-9
    off) stay as written."""
    src = tmp_path / "one.urdf"
    src.write_text(URDF.replace('<axis xyz="0 1 0"/>', '<axis xyz="1e-12 1 0"/>\n    '
                                '<origin rpy="1.57079632679 1.5708 -3.14159265359"/>')
                   .replace('<origin xyz="0 0 -0.5"/>',
                            '<origin xyz="0 0 -0.5" rpy="1.570796325 0 0"/>'))
    assert main(["check", str(src)]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[out.index(SNAPPED) + 1:out.index("ignored:")] == [
        f"  {src}:12:51: joint 'hinge'.axis[0]: written 1e-12, read as 0 (0.0, 1e-12 off)",
        f"  {src}:13:13: joint 'hinge'.origin.rpy[0]: written 1.57079632679, read as pi/2 "
        "(1.5707963267948966, 4.9e-12 off)",
        f"  {src}:13:13: joint 'hinge'.origin.rpy[2]: written -3.14159265359, read as -pi "
        "(-3.141592653589793, 2.1e-13 off)"]


def test_check_ok(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["check", "examples/arm3.yaml"]) == 0
    assert "3 actuated joint(s): yaw, shoulder, extend" in capsys.readouterr().out


def test_check_lists_what_was_read_and_ignored(tmp_path: Path,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    src = tmp_path / "one.urdf"
    src.write_text(URDF)
    assert main(["check", str(src)]) == 0
    out = capsys.readouterr().out.splitlines()
    read, snapped, ignored = out.index("read:"), out.index(SNAPPED), out.index("ignored:")
    assert out[snapped + 1:ignored] == ["  nothing: every angle and axis as written"]
    assert out[read + 1:snapped] == [
        "  gravity [0, 0, -9.81] m/s^2",
        "  joint 'hinge' (q[0]): revolute, 'base' -> 'rod', axis [0, 1, 0], range [-1, 2] rad, "
        "effort limit 30 N m, velocity limit 5 rad/s, friction viscous 0.5 N m s/rad coulomb "
        "0.25 N m, armature 0 kg m^2",
        "  body 'base': massless frame",
        "  body 'rod': mass 2 kg, COM [0, 0, -0.5] m, inertia (ixx iyy izz ixy ixz iyz) "
        "[0.1, 0.1, 0.01, 0, 0, 0] kg m^2"]
    assert out[ignored + 1:ignored + 4] == [
        "  <gazebo> (first at line 3): simulator settings",
        "  <link>/<visual> x2 (first at line 6): geometry, not dynamics",
        "  <joint>/<safety_controller> (first at line 15): the ROS controller's soft limits"]
    assert main(["check", "examples/arm3.yaml"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[out.index("ignored:") + 1] == "  nothing: everything in the file was read"
