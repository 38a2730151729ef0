"""ctcgen.bindings.kernel: the Kernel's gains from settling times (the closed form,
rtol 1e-15; the description's by default; bad times refused), its metadata, and a
build by another ctcgen version refused with the command that rebuilds it."""
from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

import ctcgen
import ctcgen.codegen.emit
import ctcgen.pipeline.stages
from ctcgen.bindings.kernel import KernelError, StaleBuildError
from ctcgen.cli import main

from helpers import ROOT


def test_gains_from_settling_time(built) -> None:
    from ctcgen.control.gains import gains
    from ctcgen.core.settling import settling_constant

    k = built("double_pendulum")
    P = settling_constant(0.02)
    assert P == pytest.approx(5.8339, abs=1e-4)
    assert (1 + P) == pytest.approx(0.02 * np.exp(P), rel=1e-14)
    g = k.gains_from_settling_time([0.8, 0.6])
    np.testing.assert_allclose(g.kp, (P / np.array([0.8, 0.6])) ** 2, rtol=1e-15)
    np.testing.assert_allclose(g.kv, 2 * P / np.array([0.8, 0.6]), rtol=1e-15)
    d = k.default_gains()  # the description's settling_time: [0.8, 0.6]
    np.testing.assert_array_equal(d.kp, g.kp)
    np.testing.assert_allclose(gains([0.8, 0.6]).kp, g.kp, rtol=1e-15)
    for bad in ([0.0, 1.0], [-1.0, 1.0], [np.inf, 1.0], [np.nan, 1.0]):
        with pytest.raises(KernelError, match="settling time"):
            k.gains_from_settling_time(bad)


def test_kernel_metadata(built) -> None:
    k = built("arm3")
    assert k.nq == 3
    assert k.joint_names == ("yaw", "shoulder", "extend")
    assert [j["type"] for j in k.manifest["joints"]] == ["revolute", "revolute", "prismatic"]


def test_build_by_another_version(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                  capsys: pytest.CaptureFixture[str]) -> None:
    src, out = ROOT / "examples" / "pendulum.yaml", tmp_path / "out"
    with monkeypatch.context() as m:
        for module in (ctcgen, ctcgen.codegen.emit, ctcgen.pipeline.stages):
            m.setattr(module, "__version__", "0.0.1")
        ctcgen.build(src, out)
    with pytest.raises(StaleBuildError) as info:
        ctcgen.load(out)
    assert str(info.value) == (
        f"{out}: built by ctcgen 0.0.1 (manifest format 1), which ctcgen "
        f"{ctcgen.__version__} cannot load; rebuild with `ctcgen build {src} -o {out} --force`")
    assert info.value.exit_code == 2
    assert main(["verify", str(src), "-o", str(out), "-n", "10"]) == 0  # commands rebuild it
    assert "ctcgen's version changed" in capsys.readouterr().err
    assert ctcgen.load(out).manifest["versions"]["ctcgen"] == ctcgen.__version__
    # the same ctcgen version, but a manifest of another format (MAJOR) or of none
    text = (out / "manifest.json").read_text()
    major = json.loads(text)["format_version"]["major"]
    for version, shown in ({"major": major + 1, "minor": 0}, f"{major + 1}"), (None, "(none)"):
        (out / "manifest.json").write_text(json.dumps({**json.loads(text),
                                                       "format_version": version}))
        with pytest.raises(StaleBuildError, match=rf"\(manifest format {re.escape(shown)}\)"):
            ctcgen.load(out)
    (out / "manifest.json").write_text("{")
    with pytest.raises(StaleBuildError, match=r"manifest\.json cannot be read"):
        ctcgen.load(out)
