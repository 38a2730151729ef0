"""Options that stick (issue #12, sections 3, 4 and 6): overlays and --settling-time,
options recorded by a build and reused. The up-to-date fingerprint, damaged outputs and
files ctcgen did not write are in tests/bindings/test_output.py, a build by another
version in tests/bindings/test_kernel.py."""
from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

import ctcgen
import ctcgen.bindings.output as bo
import ctcgen.codegen.emit
import ctcgen.pipeline.stages
from ctcgen.cli import main
from ctcgen.core.errors import DescriptionError
from ctcgen.description import load_description

from helpers import ROOT

RRBOT = ROOT / "examples" / "rrbot.urdf"


@pytest.fixture(autouse=True)
def _numbers_only(monkeypatch: pytest.MonkeyPatch) -> None:
    """This module checks the options a build records and reuses, and numbers: its
    extensions compile at -O0 in C99 (the same IEEE results as the default flags,
    helpers.numbers_only_cflags; the default flags are conftest's ``built``)."""
    monkeypatch.setenv("CTCGEN_CFLAGS", "-O0 -std=c99")

OVERLAY = """# settings a URDF cannot hold
controller:
  settling_time: [0.4, 0.6]
  threshold: 0.05
joints:
  shoulder: {armature: 0.02, friction: {viscous: 0.3}}
  elbow:
    friction: {coulomb: 0.1}
    limits: {velocity: 3.0}
"""


def write(folder: Path, name: str, text: str) -> Path:
    path = folder / name
    path.write_text(text)
    return path


def manifest(folder: Path) -> dict:
    return json.loads((folder / "manifest.json").read_text())


# --------------------------------------------------------------------------- overlay


def test_overlay_adds_what_a_urdf_cannot_say(tmp_path: Path) -> None:
    ov = write(tmp_path, "rrbot.ctcgen.yaml", OVERLAY)
    plain, merged = load_description(RRBOT), load_description(RRBOT, overlay=ov)
    assert merged.controller.settling_time == (0.4, 0.6) and merged.controller.threshold == 0.05
    shoulder, elbow = merged.actuated
    # key by key: the URDF's coulomb friction and effort limits stay
    assert (shoulder.armature, shoulder.viscous, shoulder.coulomb) == (0.02, 0.3, 0.05)
    assert (elbow.viscous, elbow.coulomb, elbow.velocity) == (0.1, 0.1, 3.0)
    assert elbow.effort == plain.actuated[1].effort  # the URDF's limits are kept, key by key
    assert merged.links == plain.links
    out = tmp_path / "out"
    assert main(["build", str(RRBOT), "--overlay", str(ov), "-o", str(out), "-q"]) == 0
    k = ctcgen.load(out)
    assert [j.armature for j in plain.actuated] == [0.0, 0.0]
    q = np.array([0.3, -0.7])
    M_ref = ctcgen.load(_plain_build(tmp_path)).mass_matrix(q)
    np.testing.assert_allclose(k.mass_matrix(q) - M_ref, np.diag([0.02, 0.0]), atol=1e-12)
    np.testing.assert_allclose(k.friction_force([1.0, -2.0]), [-(0.3 + 0.05), -(0.1 * -2.0 - 0.1)],
                               rtol=1e-12)
    opts = manifest(out)["options"]
    assert opts["overlay"] == ov.name and len(opts["overlay_sha256"]) == 64
    np.testing.assert_allclose(k.default_gains().kv, ctcgen.gains(1.0, 0.05).kv[0] /
                               np.array([0.4, 0.6]), rtol=1e-12)


def _plain_build(tmp_path: Path) -> Path:
    out = tmp_path / "plain"
    ctcgen.build(RRBOT, out)
    return out


def test_overlay_on_a_yaml_description_renames_and_sets_gravity(tmp_path: Path) -> None:
    ov = write(tmp_path, "o.yaml", "name: moon_pendulum\ngravity: [0, 0, -1.62]\n")
    desc = load_description(ROOT / "examples" / "pendulum.yaml", overlay=ov)
    assert desc.name == "moon_pendulum" and desc.gravity == (0.0, 0.0, -1.62)


def test_overlay_errors_point_into_the_overlay(tmp_path: Path,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    ov = write(tmp_path, "o.yaml",
               "joints:\n  elbw: {armature: 0.1}\n  shoulder: {axis: [1, 0, 0]}\n")
    assert main(["check", str(RRBOT), "--overlay", str(ov)]) == 2
    err = capsys.readouterr().err.splitlines()
    assert err == [f"{ov}:2:3: joints.elbw: no joint named 'elbw' in the description; "
                   "did you mean 'elbow'?",
                   f"{ov}:3:14: joints.shoulder.axis: an overlay sets only armature, friction, "
                   "limits and logged_effort of a joint; change the joint itself in the "
                   "description"]
    ov = write(tmp_path, "o.yaml", "joints:\n  elbow: {friction: {viscus: 0.1}, armature: -2}\n")
    with pytest.raises(DescriptionError) as info:
        load_description(RRBOT, overlay=ov)
    assert str(info.value).splitlines() == [
        f"{ov}:2:22: joint 'elbow'.friction.viscus: unknown key; did you mean 'viscous'?",
        f"{ov}:2:46: joint 'elbow'.armature: must be >= 0, got -2; write a value >= 0"]
    ov = write(tmp_path, "o.yaml", "controller:\n  settling_time: [0.5, -1]\n")
    with pytest.raises(DescriptionError, match=r"o.yaml:2:24: controller.settling_time\[1\]: "
                                               r"must be > 0, got -1"):
        load_description(RRBOT, overlay=ov)
    ov = write(tmp_path, "o.yaml", "controler: {settling_time: 1}\n")
    with pytest.raises(DescriptionError, match=r"o.yaml:1:1: controler: unknown key; "
                                               r"did you mean 'controller'\?"):
        load_description(RRBOT, overlay=ov)
    with pytest.raises(DescriptionError, match=r"missing.yaml:1:1: \(file\): cannot read"):
        load_description(RRBOT, overlay=tmp_path / "missing.yaml")


def test_settling_time_option(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["check", str(RRBOT), "--settling-time", "0.5,0.25", "-q"]) == 0
    assert main(["check", str(RRBOT), "--settling-time", "0.5,0.25,1"]) == 2
    assert "--settling-time:1:1: controller.settling_time: expected one value or 2" in \
        capsys.readouterr().err
    assert main(["check", str(RRBOT), "--settling-time", "1e-300"]) == 2
    assert "not finite" in capsys.readouterr().err
    with pytest.raises(SystemExit) as info:
        main(["build", str(RRBOT), "--settling-time", "fast"])
    assert info.value.code == 2
    assert "'fast' is not a number" in capsys.readouterr().err
    ov = write(tmp_path, "o.yaml", OVERLAY)  # the option wins over the overlay
    desc = load_description(RRBOT, overlay=ov, settling_time=0.8)
    assert desc.controller.settling_time == (0.8, 0.8) and desc.controller.threshold == 0.05


def test_import_writes_the_merged_description(tmp_path: Path) -> None:
    ov = write(tmp_path, "o.yaml", OVERLAY)
    out = tmp_path / "rrbot.yaml"
    assert main(["import", str(RRBOT), "--overlay", str(ov), "-o", str(out), "-q"]) == 0
    again = load_description(out)
    merged = load_description(RRBOT, overlay=ov)
    assert again.normalised() == {**merged.normalised()}
    assert again.actuated[0].armature == 0.02


# --------------------------------------------------------------------------- recorded options


def test_verify_and_simulate_reuse_the_build_options(tmp_path: Path,
                                                     capsys: pytest.CaptureFixture[str]) -> None:
    """Today `simulate -o DIR` rebuilt a float build as double, and --mimic had to be
    repeated on every command."""
    mimic = ROOT / "tests" / "fixtures" / "bad_urdf" / "mimic.urdf"
    out = tmp_path / "out"
    assert main(["build", str(mimic), "--mimic", "independent", "--precision", "float",
                 "--settling-time", "0.3", "-o", str(out), "-q"]) == 0
    opts = manifest(out)["options"]
    assert (opts["precision"], opts["mimic"], opts["settling_time"]) == ("float", "independent",
                                                                         [0.3])
    stamp = (out / bo.STAMP).read_text()
    assert main(["simulate", str(mimic), "-o", str(out)]) == 0
    captured = capsys.readouterr()
    assert "up to date" in captured.err and "rebuild   " not in captured.err
    assert (out / bo.STAMP).read_text() == stamp  # not rebuilt
    assert ctcgen.load(out).dtype == np.float32
    # an explicit option that differs wins: rebuilt with it, and said so
    assert main(["verify", str(mimic), "-o", str(out), "-n", "20", "--precision", "double"]) == 0
    err = capsys.readouterr().err
    assert f"rebuild   {out}: --precision double differs from the build's float" in err
    opts = manifest(out)["options"]
    assert (opts["precision"], opts["mimic"], opts["settling_time"]) == ("double", "independent",
                                                                         [0.3])


def test_a_deleted_recorded_overlay_says_where_it_was_recorded(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]) -> None:
    """verify and simulate reuse the overlay a build recorded: once it is deleted, the
    message names the build's manifest as the path's origin and the two ways on (the
    new path with --overlay, or a build without it), which both work."""
    monkeypatch.chdir(tmp_path)
    shutil.copy(ROOT / "examples" / "double_pendulum.yaml", "dp.yaml")
    write(tmp_path, "ov.yaml", "controller: {settling_time: 0.7}\n")
    assert main(["build", "dp.yaml", "--overlay", "ov.yaml", "-o", "out", "--no-compile",
                 "-q"]) == 0
    Path("ov.yaml").rename("moved.yaml")
    want = (f"{tmp_path / 'ov.yaml'}:1:1: (file): cannot read (no such file): this overlay was "
            f"recorded by the build in {Path('out') / 'manifest.json'} and is reused with its "
            "other options; pass --overlay with its new path, or rebuild without it: "
            "ctcgen build dp.yaml -o out")
    for command in (["verify", "dp.yaml", "-o", "out", "-n", "5"],
                    ["simulate", "dp.yaml", "-o", "out"]):
        capsys.readouterr()
        assert main(command) == 2
        assert capsys.readouterr().err.splitlines() == [want]
    _, opts, _ = ctcgen.pipeline.stages.reuse_options("dp.yaml", "out", {"overlay": "moved.yaml"})
    assert opts["overlay"] == "moved.yaml"  # the new path: accepted
    assert load_description("dp.yaml", overlay=opts["overlay"]).controller.settling_time == \
        (0.7, 0.7)
    assert main(["build", "dp.yaml", "-o", "out", "--no-compile", "-q"]) == 0  # without it
    _, opts, _ = ctcgen.pipeline.stages.reuse_options("dp.yaml", "out", {})
    assert opts["overlay"] is None


def test_simulate_finds_the_default_folder_of_a_build(tmp_path: Path,
                                                      monkeypatch: pytest.MonkeyPatch,
                                                      capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.chdir(tmp_path)
    shutil.copy(ROOT / "tests" / "fixtures" / "bad_urdf" / "mimic.urdf", "m.urdf")
    assert main(["build", "m.urdf", "--mimic", "independent", "--precision", "float", "-q"]) == 0
    (folder,) = [p.parent for p in Path("generated").glob("*/manifest.json")]
    capsys.readouterr()
    assert main(["simulate", "m.urdf"]) == 0  # no --mimic: taken from generated/NAME
    assert "up to date" in capsys.readouterr().err
    assert ctcgen.load(folder).dtype == np.float32
