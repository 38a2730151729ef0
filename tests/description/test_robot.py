"""ctcgen.description.robot: the frozen description. Its hash is of the normalised
content (not the file: source, line numbers and layout do not count; every value
does) and equals the one generated/ recorded; c_name and internal_name give the
identifiers of the generated C; the tree queries on arm3 (a fixed tool link)."""
from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from ctcgen.description import load_description
from ctcgen.description.robot import c_name, internal_name

from helpers import EXAMPLES, ROOT


@pytest.mark.parametrize("name", EXAMPLES)
def test_the_hash_is_the_one_generated_recorded(name: str) -> None:
    manifest = json.loads((ROOT / "generated" / name / "manifest.json").read_text())
    assert load_description(ROOT / "examples" / f"{name}.yaml").sha256 == \
        manifest["source_sha256"]


def test_the_hash_sees_values_not_the_file() -> None:
    desc = load_description(ROOT / "examples" / "arm3.yaml")
    moved = dataclasses.replace(
        desc, source="elsewhere.yaml",
        links=tuple(dataclasses.replace(lk, line=lk.line + 7) for lk in desc.links))
    assert moved.links == desc.links  # line is not compared
    assert moved.sha256 == desc.sha256
    heavier = dataclasses.replace(desc.links[1], mass=np.nextafter(desc.links[1].mass, 2e9))
    changed = dataclasses.replace(desc, links=(desc.links[0], heavier, *desc.links[2:]))
    assert changed != desc and changed.sha256 != desc.sha256
    with pytest.raises(dataclasses.FrozenInstanceError):
        desc.name = "other"  # type: ignore[misc]


def test_tree_queries_on_a_fixed_link() -> None:
    desc = load_description(ROOT / "examples" / "arm3.yaml")
    fixed = [j for j in desc.joints if j.type == "fixed"]
    assert fixed and all(j.index == -1 for j in fixed)
    assert desc.nq == len(desc.joints) - len(fixed) == 3
    assert [j.index for j in desc.actuated] == [0, 1, 2]
    assert desc.joint_names == tuple(j.name for j in desc.actuated)
    first = desc.actuated[0]
    assert sorted(desc.subtree_links(first)) == sorted(lk.name for lk in desc.links
                                                       if lk.name != desc.root)
    last = desc.actuated[-1]
    assert set(desc.subtree_links(last)) == {last.child, *(j.child for j in fixed)}
    link = desc.link(last.child)
    ixx, iyy, izz, ixy, ixz, iyz = link.inertia
    np.testing.assert_array_equal(link.inertia_matrix(),
                                  [[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    assert first.unit == "rad" and first.effort_unit == "N m"


@pytest.mark.parametrize(("name", "ident"), [
    ("shoulder", "shoulder"), ("Gelenk-ü 2", "Gelenk_u_2"), ("2nd", "j_2nd"),
    ("a.b/c", "a_b_c"), ("é", "e")])
def test_c_name(name: str, ident: str) -> None:
    assert c_name(name) == ident


@pytest.mark.parametrize(("name", "prefix"), [
    ("arm3", "arm3"), ("robot_", "robot"), ("my__robot", "my_robot"), ("_", "robot"),
    ("a___b_", "a_b")])
def test_internal_name(name: str, prefix: str) -> None:
    assert internal_name(name) == prefix


def test_angles_near_pi_over_2_read_as_pi_over_2_and_hashed(tmp_path) -> None:
    """arm3's shoulder origin (rpy [pi/2, 0, 0], axis [0, 0.2, 1]) written with
    1.57079632679 (pi/2 to 12 digits) and a 1e-12 axis component: read as pi/2 and 0, so
    the joints equal the example's; the snapped values (place, as written, as read; not
    the line) are in the hash. 1.5708 is kept as written."""
    text = (ROOT / "examples" / "arm3.yaml").read_text()
    exact = load_description(ROOT / "examples" / "arm3.yaml")
    assert exact.snapped == ()

    def variant(rpy: str, axis: str, name: str):
        path = tmp_path / name
        path.write_text(text.replace("rpy: [pi/2, 0, 0]}", f"rpy: {rpy}}}")
                        .replace("axis: [0, 0.2, 1]", f"axis: {axis}"))
        return load_description(path)
    near = variant("[1.57079632679, 0, 0]", "[1e-12, 0.2, 1]", "near.yaml")
    moved = variant("[1.57079632679,  0, 0]", "[1e-12,  0.2, 1]", "moved.yaml")
    coarse = variant("[1.5708, 0, 0]", "[1e-9, 0.2, 1]", "coarse.yaml")
    assert near.joints == exact.joints and coarse.snapped == ()
    assert [(s.place, s.written, s.read_as, s.read_as_text) for s in near.snapped] == [
        ("joint 'shoulder'.origin.rpy[0]", 1.57079632679, np.pi / 2, "pi/2"),
        ("joint 'shoulder'.axis[0]", 1e-12, 0.0, "0")]
    assert near.sha256 != exact.sha256 and near.sha256 == moved.sha256
    shoulder = next(j for j in coarse.joints if j.name == "shoulder")
    assert shoulder.rpy[0] == 1.5708 and shoulder.axis[0] != 0.0
