"""ctcgen.bindings.output: the build stamp (what makes a build out of date: each part
of the fingerprint, a damaged or missing file), the source hash over the templates,
what a build may overwrite or remove (never a user's file, never outside its folder),
and the install lock."""
from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

import ctcgen
import ctcgen.bindings.output as bo
from ctcgen.cli import main

from helpers import ROOT


@pytest.fixture(autouse=True)
def _numbers_only(monkeypatch: pytest.MonkeyPatch) -> None:
    """This module checks what makes a build out of date and what it may touch, not the
    kernels' speed: its extensions compile at -O0 in C99 (the same IEEE results as the
    default flags, helpers.numbers_only_cflags; the default flags are conftest's
    ``built``). A change of CTCGEN_CFLAGS from this value still rebuilds (below)."""
    monkeypatch.setenv("CTCGEN_CFLAGS", "-O0 -std=c99")


def test_fingerprint_changes_rebuild(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                     capsys: pytest.CaptureFixture[str]) -> None:
    src, out = ROOT / "examples" / "pendulum.yaml", tmp_path / "out"
    # --no-resources: six builds, none of whose resources.json this test reads
    args = ["build", str(src), "-o", str(out), "--no-compile", "--no-resources"]
    assert main(args) == 0
    assert main(args) == 0
    assert "up to date" in capsys.readouterr().err
    monkeypatch.setenv("CTCGEN_CFLAGS", "-O1")
    assert main(args) == 0
    assert f"rebuild   {out}: CTCGEN_CFLAGS changed since it was built" in capsys.readouterr().err
    monkeypatch.setattr(bo, "ctcgen_source_sha256", lambda: "0" * 64)  # an edited template
    assert main(args) == 0
    assert "ctcgen's source (generator, templates or bindings) changed" in capsys.readouterr().err
    monkeypatch.setattr(bo, "_compiler_identity", lambda cc: "/opt/cc: other cc 1.0")
    assert main(args) == 0
    assert "the C compiler changed" in capsys.readouterr().err
    monkeypatch.setattr(ctcgen, "__version__", "99.0")
    assert main(args) == 0
    assert "ctcgen's version changed" in capsys.readouterr().err
    assert main(args) == 0
    assert "up to date" in capsys.readouterr().err


def test_source_hash_covers_templates(tmp_path: Path) -> None:
    tree = tmp_path / "templates"
    shutil.copytree(ROOT / "templates", tree)
    before = bo.tree_sha256([tree])
    (tree / "c/kernel.c.j2").write_text((tree / "c/kernel.c.j2").read_text() + "\n")
    assert bo.tree_sha256([tree]) != before
    # The folders ctcgen runs from: the checkout (editable install) or site-packages.
    import ctcgen
    import ctcgen.templates

    roots = [Path(ctcgen.__file__).parent, Path(ctcgen.templates.__file__).parent,
             Path(bo.__file__).parent]
    assert any((r / "c/kernel.c.j2").is_file() for r in roots)
    assert bo.ctcgen_source_sha256() == bo.tree_sha256(roots)


def test_damaged_outputs_are_rebuilt(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    src, out = ROOT / "examples" / "pendulum.yaml", tmp_path / "out"
    assert main(["build", str(src), "-o", str(out), "-q"]) == 0
    (ext,) = out.glob("_pendulum_cffi_*")
    ext.write_bytes(ext.read_bytes()[:100])  # truncated
    assert main(["build", str(src), "-o", str(out)]) == 0
    assert f"rebuild   {out}: {ext.name} was changed or damaged since it was built" in \
        capsys.readouterr().err
    assert ctcgen.load(out).mass_matrix([0.1]).shape == (1, 1)
    source = (out / "pendulum.c").read_bytes()
    (out / "pendulum.c").unlink()
    assert main(["build", str(src), "-o", str(out), "--no-compile"]) == 0
    assert "pendulum.c is missing" in capsys.readouterr().err
    assert (out / "pendulum.c").read_bytes() == source  # written again, the same bytes


def test_build_refuses_to_overwrite_a_users_file(tmp_path: Path,
                                                 capsys: pytest.CaptureFixture[str]) -> None:
    src, out = ROOT / "examples" / "pendulum.yaml", tmp_path / "pkg"
    out.mkdir()
    (out / "__init__.py").write_text("# mine\n")
    assert main(["build", str(src), "-o", str(out), "--no-compile"]) == 2
    err = capsys.readouterr().err
    assert f"{out / '__init__.py'}: not written by ctcgen" in err and "--force" in err
    assert (out / "__init__.py").read_text() == "# mine\n"
    assert not (out / "manifest.json").exists() and not (out / "pendulum.c").exists()
    assert main(["build", str(src), "-o", str(out), "--no-compile", "--force", "-q"]) == 0
    assert "ctcgen" in (out / "__init__.py").read_text()
    file = tmp_path / "file"
    file.write_text("x")
    assert main(["build", str(src), "-o", str(file), "--no-compile"]) == 2
    assert "not a folder" in capsys.readouterr().err


def test_robot_b_into_robot_as_folder(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "out"
    assert main(["build", str(ROOT / "examples" / "pendulum.yaml"), "-o", str(out), "-q"]) == 0
    (out / "notes.txt").write_text("mine")
    before = sorted(p.name for p in out.iterdir())
    dp = str(ROOT / "examples" / "double_pendulum.yaml")
    assert main(["build", dp, "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert "holds the build of robot 'pendulum'" in err and "--force" in err
    assert sorted(p.name for p in out.iterdir()) == before
    assert main(["build", dp, "-o", str(out), "--force", "-q"]) == 0
    left = sorted(str(p.relative_to(out)) for p in out.rglob("*") if p.is_file())
    assert not [p for p in left if "pendulum" in p and "double_pendulum" not in p], left
    assert "notes.txt" in left
    assert ctcgen.load(out).name == "double_pendulum"


def test_edited_manifest_and_stamp_never_reach_outside_the_folder(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out, outside = tmp_path / "out", tmp_path / "outside.txt"
    outside.write_text("keep")
    src = str(ROOT / "examples" / "pendulum.yaml")
    assert main(["build", src, "-o", str(out), "--no-compile", "-q"]) == 0
    stamp = json.loads((out / bo.STAMP).read_text())
    stamp["files"][str(outside)] = "0" * 64
    (out / bo.STAMP).write_text(json.dumps(stamp))
    assert main(["build", src, "-o", str(out), "--no-compile"]) == 0
    assert f"rebuild   {out}: the build stamp is damaged" in capsys.readouterr().err
    data = json.loads((out / "manifest.json").read_text())
    data["files"] += ["../outside.txt", str(outside)]
    (out / "manifest.json").write_text(json.dumps(data))
    dp = str(ROOT / "examples" / "double_pendulum.yaml")
    assert main(["build", dp, "-o", str(out), "--no-compile", "--force", "-q"]) == 0
    assert outside.read_text() == "keep"


def test_a_build_leaves_no_lock_file(tmp_path: Path) -> None:
    out = tmp_path / "gen" / "pend"
    src = str(ROOT / "examples" / "pendulum.yaml")
    assert main(["build", src, "-o", str(out), "-q"]) == 0
    assert main(["build", src, "-o", str(out), "-q", "--force"]) == 0
    left = sorted(p.name for p in (tmp_path / "gen").iterdir())
    assert left == ["pend"], left  # no .pend.lock, no staging folder


def test_install_lock_excludes_and_cleans_up_under_contention(tmp_path: Path) -> None:
    """Threads stand in for processes: flock locks belong to open files, not processes."""
    import threading
    import time

    from ctcgen.bindings.output import _install_lock

    out = tmp_path / "robot"
    inside, most, lock = [0], [0], threading.Lock()

    def work() -> None:
        for _ in range(20):
            with _install_lock(out):
                with lock:
                    inside[0] += 1
                    most[0] = max(most[0], inside[0])
                time.sleep(0.0005)
                with lock:
                    inside[0] -= 1

    threads = [threading.Thread(target=work) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=60)
    assert most[0] == 1 and inside[0] == 0
    assert list(tmp_path.iterdir()) == []
