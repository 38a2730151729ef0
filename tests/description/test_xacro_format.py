"""xacro descriptions: expanded in-process by the PyPI xacro package, with ctcgen's own
$(find) (--package, AMENT_PREFIX_PATH, ROS_PACKAGE_PATH), equal to the URDF expanded by
hand; xacro's errors one line at the xacro file and line; the expansion kept beside the
build; identify --patch of a xacro."""
from __future__ import annotations

import hashlib
import json
import re
import sys
from pathlib import Path

import pytest

from ctcgen.core.errors import DescriptionError, UsageError
from ctcgen.description import load_description

from helpers import ROOT, require, run_cli

require("xacro")  # the extra ctcgen[xacro]; in the test extra, so CI has it

FIXTURES = ROOT / "tests" / "fixtures" / "xacro"
XACRO = FIXTURES / "arm.urdf.xacro"
EXPANDED = FIXTURES / "arm.urdf"  # the expansion with the default arguments, by hand
PACKAGE = FIXTURES / "arm_parts"
PACKAGES = {"packages": {"arm_parts": str(PACKAGE)}}


def _prefixed(text: str, prefix: str) -> str:
    """EXPANDED's text with every link and joint name but world's prefixed."""
    return re.sub(r'(<(?:link|joint) name="|link=")(?!world")', rf"\g<1>{prefix}", text)


def test_macros_properties_math_includes_find_and_conditionals_expand_to_the_urdf() -> None:
    """Macros (default and block parameters), properties, math (pi, **, arithmetic of
    properties), an include through $(find), xacro:if: the same description as the URDF
    written by hand, to the last bit (the hash of the normalised description, from which
    the kernels are generated)."""
    desc = load_description(XACRO, extra=PACKAGES)
    reference = load_description(EXPANDED)
    assert desc.sha256 == reference.sha256
    assert (desc.links, desc.joints, desc.name) == (reference.links, reference.joints,
                                                   reference.name)
    assert desc.source == str(XACRO.relative_to(ROOT)) or desc.source == str(XACRO)
    assert desc.expanded is not None and '<mass value="1.5"/>' in desc.expanded


def test_arguments_and_unless(tmp_path: Path) -> None:
    """--xacro-arg prefix:=left_ with_tool:=false: every name prefixed, and the
    counterweight of xacro:unless instead of the tool."""
    desc = load_description(XACRO, extra={**PACKAGES, "xacro_args": {
        "prefix": "left_", "with_tool": "false"}})
    text = EXPANDED.read_text()
    text = re.sub(r'  <link name="tool">.*</joint>\n', """  <link name="counterweight">
    <inertial><mass value="0.5"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial></link>
  <joint name="counterweight_mount" type="fixed">
    <parent link="lower"/><child link="counterweight"/><origin xyz="0 0 -0.0625"/>
  </joint>
""", text, flags=re.DOTALL)
    reference = tmp_path / "left.urdf"
    reference.write_text(_prefixed(text, "left_"))
    assert desc.sha256 == load_description(reference).sha256
    assert desc.joint_names == ("left_shoulder", "left_elbow")


def test_find_through_the_ros_environment(tmp_path: Path,
                                          monkeypatch: pytest.MonkeyPatch) -> None:
    """$(find arm_parts) without --package: from ROS_PACKAGE_PATH (the folder under a
    root whose package.xml names it), or AMENT_PREFIX_PATH (PREFIX/share/NAME listed in
    the ament index); --package comes first."""
    import shutil

    from ctcgen.description.xacro_format import find_package

    reference = load_description(EXPANDED).sha256
    ros = tmp_path / "ros" / "src" / "deep" / "parts_folder"  # named by package.xml
    shutil.copytree(PACKAGE, ros)
    monkeypatch.setenv("ROS_PACKAGE_PATH", str(tmp_path / "ros"))
    monkeypatch.delenv("AMENT_PREFIX_PATH", raising=False)
    assert find_package("arm_parts", {}) == str(ros)
    assert load_description(XACRO).sha256 == reference
    prefix = tmp_path / "install"
    shutil.copytree(PACKAGE, prefix / "share" / "arm_parts")
    index = prefix / "share" / "ament_index" / "resource_index" / "packages"
    index.mkdir(parents=True)
    (index / "arm_parts").write_text("")
    monkeypatch.setenv("AMENT_PREFIX_PATH", f"/nonexistent:{prefix}")
    assert find_package("arm_parts", {}) == str(prefix / "share" / "arm_parts")
    assert load_description(XACRO).sha256 == reference
    assert find_package("arm_parts", {"arm_parts": "x"}) == str(Path("x").resolve())


def _variant(tmp_path: Path, old: str, new: str, file: Path = XACRO) -> Path:
    """A copy of the fixture (and its package) with ``old`` replaced by ``new`` in
    ``file``."""
    import shutil

    shutil.copytree(FIXTURES, tmp_path / "x")
    path = tmp_path / "x" / file.relative_to(FIXTURES)
    text = path.read_text()
    assert old in text
    path.write_text(text.replace(old, new, 1))
    return tmp_path / "x" / XACRO.name


BAD = {
    # name: (old, new, file, extra CLI arguments, the message after "FILE:")
    "missing_include": ('urdf/parts.xacro"', 'urdf/part.xacro"', XACRO, (),
                        "arm.urdf.xacro:13:51: (xacro): xacro:include: no such file "
                        "arm_parts/urdf/part.xacro"),
    "unknown_package": ("$(find arm_parts)", "$(find arm_partz)", XACRO, (),
                        "arm.urdf.xacro:13:30: (xacro): $(find arm_partz): unknown ROS "
                        "package 'arm_partz'; pass --package arm_partz=DIR"),
    "undefined_property": ("${friction}", "${frction}", PACKAGE / "urdf" / "parts.xacro", (),
                           "arm_parts/urdf/parts.xacro:23:48: (xacro): name 'frction' is "
                           "not defined when evaluating expression 'frction' (while "
                           "instantiating macro 'hinge')"),
    "undefined_arg": ('value="$(arg with_tool)"', 'value="$(arg with_tol)"', XACRO, (),
                      "arm.urdf.xacro:25:22: (xacro): $(arg with_tol): undefined xacro "
                      "argument 'with_tol'; pass --xacro-arg with_tol:=VALUE"),
    "bad_arg_value": ("", "", XACRO, ("--xacro-arg", "with_tool:=maybe"),
                      "arm.urdf.xacro:25:20: (xacro): Xacro conditional \"$(arg with_tool)\" "
                      "evaluated to \"maybe\", which is not a boolean expression"),
    "unknown_arg": ("", "", XACRO, ("--xacro-arg", "with_tools:=false"),
                    "--xacro-arg with_tools:=false: "),
    "unknown_macro": ("<xacro:rod name=\"${prefix}lower\"", "<xacro:rood name=\"${prefix}lower\"",
                      XACRO, (), "arm.urdf.xacro:17:3: (xacro): unknown macro name: "
                      "xacro:rood"),
    "expansion_problem": ('<mass value="0.25"/>', '<mass value="-0.25"/>', XACRO, (),
                          "arm.urdf.xacro (expanded):47:13: link 'tool'.mass: must be >= 0, "
                          "got -0.25; write a value >= 0 (a line of xacro's expansion"),
}


@pytest.mark.parametrize("name", sorted(BAD))
def test_a_bad_xacro_is_one_line_at_its_place(name: str, tmp_path: Path,
                                              capsys: pytest.CaptureFixture[str],
                                              monkeypatch: pytest.MonkeyPatch) -> None:
    """A missing include, an unknown package, a bad or unknown argument, ...: one line
    at the xacro file (the included one where the problem is) and line, exit 2, nothing
    written (check, and build)."""
    old, new, file, cli, message = BAD[name]
    path = _variant(tmp_path, old, new, file) if old else _variant(tmp_path, "?>", "?>")
    monkeypatch.chdir(tmp_path / "x")
    argv = [path.name, "--package", "arm_parts=arm_parts", *cli]
    code, err = run_cli(capsys, "check", *argv)
    assert code == 2 and len(err.strip().splitlines()) == 1, err
    assert message in err, err
    assert "Traceback" not in err
    code, err = run_cli(capsys, "build", *argv, "-o", "out", "-q", "--no-compile")
    assert code == 2 and not Path("out").exists(), err


def test_an_expansion_problem_points_into_the_expansion(tmp_path: Path) -> None:
    path = _variant(tmp_path, '<mass value="0.25"/>', '<mass value="-0.25"/>')
    with pytest.raises(DescriptionError) as info:
        load_description(path, extra={"packages": {"arm_parts": str(tmp_path / "x" /
                                                                     "arm_parts")}})
    (problem,) = info.value.problems
    assert problem.path == f"{path} (expanded)" and problem.field == "link 'tool'.mass"
    assert "NAME.expanded.urdf" in problem.fix and problem.line == 47
    expansion = problem.path  # the line is the expansion's
    from ctcgen.description.xacro_format import expand

    text = expand(path.read_text(), str(path), {}, {"arm_parts": str(tmp_path / "x" /
                                                                      "arm_parts")})
    assert text.splitlines()[problem.line - 1].strip() == '<mass value="-0.25"/>', expansion


def test_without_the_xacro_package_the_error_names_the_extra(
        monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "xacro", None)  # import xacro raises ImportError
    with pytest.raises(DescriptionError, match=r"arm.urdf.xacro:1:1: \(xacro\): this is a "
                                               r"xacro file.*pip install 'ctcgen\[xacro\]'"):
        load_description(XACRO, extra=PACKAGES)


def test_an_included_file_is_checked_as_safe_xml(tmp_path: Path) -> None:
    """xacro's minidom would expand entities: every included file goes through
    defusedxml first."""
    path = _variant(tmp_path, '<?xml version="1.0"?>',
                    '<?xml version="1.0"?>\n<!DOCTYPE r [<!ENTITY a "aaaa">]>',
                    PACKAGE / "urdf" / "parts.xacro")
    with pytest.raises(DescriptionError, match=r"parts.xacro:2:1: \(xml\): EntitiesForbidden"):
        load_description(path, extra={"packages": {"arm_parts": str(tmp_path / "x" /
                                                                     "arm_parts")}})


def test_the_build_keeps_the_expansion_and_records_it(tmp_path: Path,
                                                      capsys: pytest.CaptureFixture[str],
                                                      monkeypatch: pytest.MonkeyPatch
                                                      ) -> None:
    """One real build (sources only): NAME.expanded.urdf beside it, its sha256 and the
    xacro arguments and packages in the manifest's options (the folder in the stamp);
    the kernels' C is the hand-expanded URDF's, but for the source's name; verify and
    simulate reuse the recorded options (here: the build is up to date without them)."""
    from ctcgen.description.xacro_format import expand

    monkeypatch.chdir(FIXTURES)
    out = tmp_path / "out"
    argv = ["build", XACRO.name, "--package", "arm_parts=arm_parts", "--xacro-arg",
            "with_tool:=true", "-o", str(out), "--no-compile", "--no-resources", "-q"]
    code, err = run_cli(capsys, *argv)
    assert code == 0, err
    kept = (out / "xarm.expanded.urdf").read_text()
    assert kept == expand(XACRO.read_text(), XACRO.name, {"with_tool": "true"},
                          {"arm_parts": "arm_parts"})
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["source"] == XACRO.name and "xarm.expanded.urdf" in manifest["files"]
    assert manifest["options"]["extra"] == {"packages": ["arm_parts"],
                                            "xacro_args": {"with_tool": "true"}}
    assert manifest["options"]["expanded_sha256"] == hashlib.sha256(kept.encode()).hexdigest()
    stamp = json.loads((out / ".ctcgen-stamp").read_text())
    assert stamp["paths"]["package:arm_parts"] == str(PACKAGE)
    from ctcgen.pipeline.stages import reuse_options

    _, opts, notes = reuse_options(XACRO.name, out, {})
    assert opts["extra"] == {"packages": {"arm_parts": str(PACKAGE)},
                             "xacro_args": {"with_tool": "true"}} and notes == []
    _, opts, notes = reuse_options(XACRO.name, out, {"extra": {"xacro_args": {
        "with_tool": "false"}}})  # given: replaces the recorded arguments, keeps the packages
    assert opts["extra"] == {"packages": {"arm_parts": str(PACKAGE)},
                             "xacro_args": {"with_tool": "false"}}
    assert notes == [f"rebuild   {out}: the format's options --xacro-arg with_tool:=false "
                     f"--package arm_parts={PACKAGE} differ from the build's --xacro-arg "
                     f"with_tool:=true --package arm_parts={PACKAGE}"]
    reference = tmp_path / "ref"
    code, err = run_cli(capsys, "build", EXPANDED.name, "-o", str(reference),
                        "--no-compile", "--no-resources", "-q")
    assert code == 0, err
    c = (out / "xarm.c").read_text().replace(XACRO.name, EXPANDED.name)
    assert c == (reference / "xarm.c").read_text()


def test_identify_patch_of_a_xacro_writes_the_patched_expansion(tmp_path: Path) -> None:
    """--patch robot.urdf.xacro: the expansion with the identified values, the overlay
    beside it, and the xacro properties to change where a value is one used directly
    (upper_mass, a <mass value="${mass}"> of the macro rod; friction, of the hinge)."""
    import dataclasses

    from ctcgen.description.urdf import load_urdf
    from ctcgen.description.urdf_patch import write_patched

    desc = load_description(XACRO, extra=PACKAGES)
    links = tuple(dataclasses.replace(lk, mass=1.75) if lk.name == "upper" else lk
                  for lk in desc.links)
    joints = tuple(dataclasses.replace(j, coulomb=0.07, armature=0.01) if j.name == "elbow"
                   else j for j in desc.joints)
    identified = dataclasses.replace(desc, links=links, joints=joints)
    out = tmp_path / "arm.identified.urdf"
    overlay, changed, hints = write_patched(XACRO, out, identified, "Identified", PACKAGES)
    assert [h.split(": ", 1)[1] for h in hints] == [
        "xacro property upper_mass = 1.5: identified mass of upper 1.75",
        "xacro property friction = 0.0625: identified friction of elbow 0.07"]
    assert set(changed) == {"upper", "elbow"}
    patched = load_urdf(out)
    assert patched.link("upper").mass == 1.75 and patched.link("lower").mass == 0.75
    assert [j.coulomb for j in patched.joints if j.name in ("shoulder", "elbow")] == \
        [0.0625, 0.07]
    header = overlay.read_text()
    assert re.search(r"arm.urdf.xacro:9: xacro property upper_mass = 1.5: identified mass "
                     r"of upper 1.75\n", header), header
    assert re.search(r"arm.urdf.xacro:11: xacro property friction = 0.0625: identified "
                     r"friction of elbow 0.07\n", header), header
    assert "armature: 0.01" in header
    with pytest.raises(UsageError, match="declares no xacro argument 'nope'"):
        write_patched(XACRO, out, identified, "", {**PACKAGES, "xacro_args": {"nope": "1"}})


def test_xacro_options_on_another_format_are_refused() -> None:
    """--xacro-arg on a URDF would be ignored: refused, naming the option."""
    with pytest.raises(UsageError, match=r"^--xacro-arg: .*arm.urdf is a URDF <robot>, "
                                         r"which takes no such option; drop it$"):
        load_description(EXPANDED, extra={"xacro_args": {"prefix": "x"}})


def test_cli_identify_patch_of_a_xacro(tmp_path: Path, capsys: pytest.CaptureFixture[str]
                                       ) -> None:
    """``ctcgen identify arm.urdf.xacro --data LOG --patch arm.urdf.xacro -o OUT.urdf
    --report R.md``: OUT is the patched expansion (the same dynamic parameters as the
    YAML identify writes), and the properties to change are printed and in the report."""
    import dataclasses

    import numpy as np

    from ctcgen.cli import main
    from ctcgen.commands.logs import write_log
    from ctcgen.description.urdf import load_urdf
    from ctcgen.model.reference import rnea

    require("cvxpy")
    desc = load_description(XACRO, extra=PACKAGES)
    true = dataclasses.replace(desc, links=tuple(
        dataclasses.replace(lk, mass=1.75) if lk.name == "upper" else lk for lk in desc.links),
        joints=tuple(dataclasses.replace(j, coulomb=0.08) if j.name == "elbow" else j
                     for j in desc.joints))
    t = np.arange(0.0, 6.0, 4e-3)
    w = 2 * np.pi * 0.25 * np.arange(1, 5)
    amp = np.array([[0.5, 0.3, 0.2, 0.1], [0.4, -0.3, 0.2, -0.1]])
    q = np.column_stack([np.sin(np.outer(t, w)) @ a for a in amp])
    qd = np.column_stack([np.cos(np.outer(t, w)) @ (a * w) for a in amp])
    qdd = np.column_stack([-np.sin(np.outer(t, w)) @ (a * w * w) for a in amp])
    log = tmp_path / "log.csv"
    write_log(log, desc.joint_names, t, q, rnea(true, q, qd, qdd), qd, qdd)
    out, yaml, report = (tmp_path / n for n in ("arm.identified.urdf", "arm.yaml", "r.md"))
    args = ["identify", str(XACRO), "--package", f"arm_parts={PACKAGE}", "--data", str(log)]
    capsys.readouterr()
    assert main([*args, "--patch", str(XACRO), "-o", str(out), "--report", str(report)]) == 0
    printed = [ln[len("xacro: change "):] for ln in capsys.readouterr().out.splitlines()
               if ln.startswith("xacro: change ")]
    assert printed and all(re.search(r"arm.urdf.xacro:\d+: xacro property (upper_mass|"
                                     r"friction|upper_length|effort) = ", h) for h in printed)
    assert "friction of elbow" in " ".join(printed)
    section = report.read_text().split("## The xacro\n", 1)[1]
    assert [ln[2:] for ln in section.splitlines() if ln.startswith("- ")] == printed
    assert main([*args, "-o", str(yaml), "-q"]) == 0
    patched, identified = load_urdf(out), load_description(yaml)
    # values within 1e-12 of the file's keep its bytes (urdf_patch), hence the tolerance
    np.testing.assert_allclose([lk.mass for lk in patched.links],
                               [lk.mass for lk in identified.links], rtol=1e-12)
    np.testing.assert_allclose([j.coulomb for j in patched.joints],
                               [j.coulomb for j in identified.joints], rtol=1e-12)
