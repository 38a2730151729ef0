"""Link and joint names that are not C identifiers (issue 12): ``shoulder.pitch``,
``upper-arm``, ``ellbogen_ü``, spaces, ``/``. Python keeps the original names; the
generated C shows their :func:`c_name` form (quoted originals only inside comments),
and two names with the same C form are an error naming both."""
from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from ctcgen.cli import main
from ctcgen.core.errors import DescriptionError
from ctcgen.description import c_name, load_description

from helpers import in_ci, numbers_only_cflags, require_tool

# original name -> its C form
NAMES = {"shoulder.pitch": "shoulder_pitch", "ellbogen_ü": "ellbogen_u",
         "wrist roll */ x": "wrist_roll____x", "tool/flange-2": "tool_flange_2"}
STRICT = ["-Wall", "-Wextra", "-Wpedantic", "-Wshadow", "-Wconversion", "-Werror"]

INERTIAL = ('<inertial><origin xyz="0 0 0.1"/><mass value="{m}"/><inertia ixx="0.01" '
            'iyy="0.01" izz="0.002" ixy="0" ixz="0" iyz="0"/></inertial>')


def _urdf(joints: list[str], links: list[str]) -> str:
    out = ['<?xml version="1.0" encoding="UTF-8"?>', '<robot name="named">',
           '  <link name="world"/>']
    out += [f'  <link name="{lk}">{INERTIAL.format(m=1.0 + i)}</link>' for i, lk in
            enumerate(links)]
    parent = "world"
    for i, (j, lk) in enumerate(zip(joints, links)):
        axis = ("0 0 1", "0 1 0", "1 0 0", "0 1 0")[i % 4]
        out.append(f'  <joint name="{j}" type="revolute"><parent link="{parent}"/>'
                   f'<child link="{lk}"/><origin xyz="0 0 0.2"/><axis xyz="{axis}"/>'
                   '<limit effort="10" velocity="2" lower="-2" upper="2"/></joint>')
        parent = lk
    return "\n".join([*out, "</robot>"]) + "\n"


def _yaml(joints: list[str], links: list[str]) -> str:
    out = ["name: named", "links:"]
    for i, lk in enumerate(links):
        out += [f"  - name: {json.dumps(lk)}", f"    mass: {1.0 + i}", "    com: [0, 0, 0.1]",
                "    inertia: {ixx: 0.01, iyy: 0.01, izz: 0.002}"]
    out.append("joints:")
    parent = "world"
    for i, (j, lk) in enumerate(zip(joints, links)):
        axis = ("[0, 0, 1]", "[0, 1, 0]", "[1, 0, 0]", "[0, 1, 0]")[i % 4]
        out += [f"  - name: {json.dumps(j)}", "    type: revolute",
                f"    parent: {json.dumps(parent)}", f"    child: {json.dumps(lk)}",
                "    origin: {xyz: [0, 0, 0.2]}", f"    axis: {axis}"]
        parent = lk
    return "\n".join(out) + "\n"


LINKS = ["upper-arm", "unterarm ü", "hand.link", "flange/tool"]


def test_c_name_rule() -> None:
    for name, ident in NAMES.items():
        assert c_name(name) == ident
    assert c_name("2nd") == "j_2nd" and c_name("hinge") == "hinge"


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["urdf", "yaml"])
def test_free_text_names_build_compile_and_round_trip(kind: str, tmp_path: Path,
                                                     monkeypatch: pytest.MonkeyPatch) -> None:
    """The kernels are the recursive formulation's (names reach the description, the C,
    the header, the manifest and the README, not the formulations, which use the symbols
    q0, qd0, ...: the SymPy Lagrangian of these four joints would cost 5 CPU s per build),
    the extensions compile at -O0 (helpers.numbers_only_cflags: the same numbers as the
    default flags) and resources.json is not measured (its functions carry the robot's
    name, not the joints'); named.c is checked strictly below by gcc's and clang's front
    ends (-fsyntax-only: what a name can break, an identifier, a comment, a string, is
    the parser's to warn about; the warnings of optimised code, the same for any names,
    are tests/e2e/test_generated.py's, at -O2, on the examples)."""
    import ctcgen

    monkeypatch.setenv("CTCGEN_CFLAGS", numbers_only_cflags("named"))
    joints = list(NAMES)
    src = tmp_path / f"named.{kind}"
    src.write_text(_urdf(joints, LINKS) if kind == "urdf" else _yaml(joints, LINKS),
                   encoding="utf-8")
    out = tmp_path / "out"
    ctcgen.build(src, out, quiet=True, resources=False, formulation="recursive")
    k = ctcgen.load(out)
    assert k.joint_names == tuple(joints)
    manifest = json.loads((out / "manifest.json").read_text(encoding="utf-8"))
    assert [j["name"] for j in manifest["joints"]] == joints
    header = (out / "named.h").read_text(encoding="utf-8")
    for i, (name, ident) in enumerate(NAMES.items()):
        # the C form, then the original quoted as an ASCII string that cannot end the comment
        quoted = json.dumps(name).replace("*/", "*\\/")
        assert f" *   {i}: {ident} {quoted}, revolute" in header
    assert header.isascii() and header.count("*/") == header.count("/*")
    readme = (out / "firmware" / "README.md").read_text(encoding="utf-8")
    assert "| 0 | shoulder.pitch (`shoulder_pitch` in C) |" in readme
    assert "| 2 | wrist roll \\*/ x (`wrist_roll____x` in C) |" in readme
    # the kernel is the same robot as with identifier names
    plain = tmp_path / f"plain.{kind}"
    idents = list(NAMES.values())
    plain_links = [c_name(lk) for lk in LINKS]
    plain.write_text(_urdf(idents, plain_links) if kind == "urdf" else
                     _yaml(idents, plain_links))
    ctcgen.build(plain, tmp_path / "plain", quiet=True, resources=False,
                 formulation="recursive", functions=("mass_matrix",))  # what it compares
    q = np.random.default_rng(0).uniform(-2, 2, (5, 4))
    np.testing.assert_array_equal(k.mass_matrix(q), ctcgen.load(tmp_path / "plain").mass_matrix(q))
    if in_ci():
        require_tool("gcc", "clang")
    compiled = 0
    for cc in ("gcc", "clang"):
        if shutil.which(cc) is None:
            continue
        for std in ("c99", "c11"):
            proc = subprocess.run([cc, f"-std={std}", "-fsyntax-only", *STRICT,
                                   str(out / "named.c")], capture_output=True, text=True)
            assert proc.returncode == 0, proc.stderr
            compiled += 1
    if not compiled:
        require_tool("gcc")


@pytest.mark.parametrize("kind", ["urdf", "yaml"])
def test_names_equal_in_c_are_an_error_naming_both(kind: str, tmp_path: Path,
                                                   monkeypatch: pytest.MonkeyPatch,
                                                   capsys: pytest.CaptureFixture[str]) -> None:
    joints = ["shoulder.pitch", "elbow", "shoulder-pitch", "wrist"]
    src = tmp_path / f"clash.{kind}"
    src.write_text(_urdf(joints, LINKS) if kind == "urdf" else _yaml(joints, LINKS))
    with pytest.raises(DescriptionError, match="joint 'shoulder-pitch' and joint "
                       r"'shoulder.pitch' \(line \d+\) are both 'shoulder_pitch' in the "
                       "generated C; rename one of them"):
        load_description(src)
    monkeypatch.chdir(tmp_path)
    assert main(["build", src.name, "-o", "out", "-q"]) == 2
    err = capsys.readouterr().err
    # at the second joint's name, naming the first one's line
    where, first = ("10:10", 8) if kind == "urdf" else ("32:11", 20)
    assert err.startswith(f"clash.{kind}:{where}: ") and f"(line {first})" in err
    assert len(err.strip().splitlines()) == 1
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("bad", [" lead", "trail ", "tab\there", "x" * 201])
def test_names_still_refused(bad: str, tmp_path: Path) -> None:
    src = tmp_path / "bad.yaml"
    src.write_text(_yaml([bad, "b", "c", "d"], LINKS))
    with pytest.raises(DescriptionError, match="is not a valid name; use printable characters"):
        load_description(src)


def test_free_text_names_survive_import_and_export(tmp_path: Path) -> None:
    from ctcgen.description import parse_description, to_yaml
    from ctcgen.description.urdf import to_urdf

    src = tmp_path / "named.urdf"
    src.write_text(_urdf(list(NAMES), LINKS), encoding="utf-8")
    desc = load_description(src)
    assert parse_description(to_yaml(desc), "named.yaml").sha256 == desc.sha256
    back = tmp_path / "back.urdf"
    back.write_text(to_urdf(desc), encoding="utf-8")
    assert load_description(back).sha256 == desc.sha256
