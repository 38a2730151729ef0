"""ctcgen.codegen.emit: the manifest's sources_sha256 is the digest of the committed
generated/ files (so a reader can check a build's files against its manifest without
ctcgen), the build options, and the template filters that lay out the C header
(exact expected text)."""
from __future__ import annotations

import hashlib
import json
import subprocess

import pytest

from ctcgen.codegen.emit import (
    MANIFEST,
    RESOURCES,
    WIDTH,
    _c_comment,
    _c_decl,
    _c_initializer,
    _md_cell,
    build_options,
    c_string,
    portable_name,
)
from ctcgen.core.errors import CodegenError

from helpers import EXAMPLES, ROOT, require_tool


@pytest.mark.parametrize("name", EXAMPLES)
def test_sources_sha256_is_the_digest_of_the_committed_files(name: str) -> None:
    folder = ROOT / "generated" / name
    manifest = json.loads((folder / MANIFEST).read_text())
    hashed = sorted(set(manifest["files"]) - {RESOURCES, MANIFEST})
    assert hashed == sorted(["__init__.py", "firmware/.gitignore", "firmware/Makefile",
                             "firmware/README.md", "firmware/main.c", f"{name}.c",
                             f"{name}.h", f"{name}_sim.c", f"{name}.hpp", "CMakeLists.txt",
                             f"cmake/{name}Config.cmake.in", f"cmake/{name}.pc.in",
                             "controller/main.cpp"])
    digest = hashlib.sha256()
    for key in hashed:
        digest.update(key.encode() + b"\0" + (folder / key).read_bytes() + b"\0")
    assert digest.hexdigest() == manifest["sources_sha256"]


def test_build_options_fill_the_defaults_and_refuse_unknown_ones() -> None:
    assert build_options("double", "auto") == {
        "precision": "double", "formulation": "auto", "mimic": "reject", "strict": False,
        "overlay": None, "overlay_sha256": None, "settling_time": None}
    runtime = build_options("float", "recursive", {"overlay": "/abs/dir/ov.yaml"}, "runtime")
    assert runtime["params"] == "runtime" and runtime["overlay"] == "ov.yaml"
    with pytest.raises(CodegenError, match=r"unknown build option\(s\) \['mimik'\]"):
        build_options("double", "auto", {"mimik": "reject"})
    with pytest.raises(CodegenError, match="unknown params 'baked'; use one of literal, runtime"):
        build_options("double", "auto", params="baked")
    assert portable_name("../x/y/robot.yaml") == portable_name("/abs/robot.yaml") == "robot.yaml"


def test_c_declarations_wrap_after_commas_within_the_width() -> None:
    assert _c_decl("int f(", []) == "int f(void);"
    assert _c_decl("int f(", ["double a", "double b"], " {") == "int f(double a, double b) {"
    params = [f"const double *restrict argument_{i}" for i in range(6)]
    text = _c_decl("int robot_function_with_a_long_name(", params)
    lines = text.splitlines()
    assert all(len(line) <= WIDTH for line in lines) and len(lines) > 1
    assert all(line.startswith("    ") for line in lines[1:])
    assert " ".join(line.strip() for line in lines) == \
        "int robot_function_with_a_long_name(" + ", ".join(params) + ");"


def test_c_initializers_comments_and_markdown_cells_are_escaped() -> None:
    assert _c_initializer("X_INIT", ["1", "2"]) == "#define X_INIT { 1, 2 }"
    values = [f"{k}.0000000000000000" for k in range(12)]
    long = _c_initializer("X_INIT", values)
    assert all(len(line) <= WIDTH for line in long.splitlines())
    assert long.splitlines()[0] == "#define X_INIT { \\" and long.endswith(" }")
    assert long.replace(" \\\n    ", " ").replace("{ ", "{ ", 1) == \
        "#define X_INIT { " + ", ".join(values) + " }"
    assert _c_comment('a */ "b"') == '"a *\\/ \\"b\\""'
    assert _md_cell("a|b `c` <d>") == "a\\|b \\`c\\` \\<d\\>"


def test_c_strings_hold_the_names_bytes(tmp_path) -> None:
    """Joint names are free text: NAME_JOINT_NAMES must hold each one's UTF-8 bytes
    exactly, whatever C would make of them (quotes, backslashes, trigraphs under -std=c99,
    control characters, non-ASCII, an octal escape followed by a digit)."""
    require_tool("cc")
    names = ['plain_1', 'quote"d', "back\\slash", "tri??=graph??/", "tab\there\nnl", "épaule",
             "/* a comment */", "// line",
             "\x01" + "7digit", "日本"]
    prog = tmp_path / "names.c"
    prog.write_text("#include <stdio.h>\nstatic const char *const n[] = {"
                    + ", ".join(c_string(n) for n in names) + "};\nint main(void) {\n"
                    "  unsigned i; const unsigned char *p;\n"
                    "  for (i = 0; i < sizeof n / sizeof *n; ++i) {\n"
                    "    for (p = (const unsigned char *)n[i]; *p; ++p) printf(\"%02x\", *p);\n"
                    "    printf(\"\\n\");\n  }\n  return 0;\n}\n")
    exe = tmp_path / "names"
    subprocess.run(["cc", "-std=c99", "-Wall", "-Werror", "-Wtrigraphs", str(prog), "-o",
                    str(exe)], check=True)
    out = subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout
    assert out.split() == [n.encode().hex() for n in names]
