"""The Python API as documented: public names that stay what they are, the block of
docs/python-api.md, and objects that are pleasant in a REPL and in process pools."""
from __future__ import annotations

import importlib
import inspect
import json
import os
import pkgutil
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from helpers import ROOT

#: Each public name and the function it must call (module, attribute).
PUBLIC = {
    "build": ("ctcgen.pipeline.stages", "build"),
    "load": ("ctcgen.bindings.kernel", "load_kernel"),
    "load_description": ("ctcgen.description", "load_description"),
    "derive": ("ctcgen.model.dynamics", "derive"),
    "gains": ("ctcgen.control.gains", "gains"),
    "verify": ("ctcgen.commands.verify", "verify"),
    "simulate": ("ctcgen.commands.simulate", "simulate"),
    "load_scenario": ("ctcgen.commands.scenario", "load_scenario"),
    "excite": ("ctcgen.commands.excite", "excite"),
    "identify": ("ctcgen.commands.identify", "identify"),
    "tune": ("ctcgen.commands.tune", "tune"),
}


def _run(code: str) -> str:
    """Run ``code`` in a fresh interpreter (so no earlier import has bound anything)."""
    proc = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True,
                          text=True, cwd=ROOT, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return proc.stdout


def _calls(obj: object, module: str, attr: str) -> bool:
    """``obj`` is the function ``attr`` of ``module`` itself."""
    return obj is getattr(importlib.import_module(module), attr)


def test_every_public_name_is_its_function_before_and_after_every_import() -> None:
    import ctcgen

    assert set(PUBLIC) <= set(ctcgen.__all__)
    assert set(ctcgen.__all__) == {*ctcgen._PUBLIC, "__version__"}
    for name, (module, attr) in PUBLIC.items():  # first use, lazily
        assert _calls(getattr(ctcgen, name), module, attr), name
    for info in pkgutil.walk_packages(ctcgen.__path__, "ctcgen."):  # every submodule
        if not info.name.endswith("__main__"):
            importlib.import_module(info.name)
    for _ in range(2):
        for name, (module, attr) in PUBLIC.items():
            assert _calls(getattr(ctcgen, name), module, attr), name
            exec(f"from ctcgen import {name} as obj", ns := {})  # noqa: S102 -- our own text
            assert _calls(ns["obj"], module, attr), name


def test_no_public_function_shares_its_name_with_a_module() -> None:
    """``ctcgen.verify`` is a function and nothing else: no module or package
    ``ctcgen.verify`` exists that an import could bind over it."""
    import ctcgen

    modules = {info.name.split(".")[1] for info in pkgutil.walk_packages(
        ctcgen.__path__, "ctcgen.") if not info.name.endswith("__main__")}
    assert modules, "no submodules found"
    assert not modules & set(ctcgen._PUBLIC), modules & set(ctcgen._PUBLIC)
    for name in ctcgen._PUBLIC:
        assert inspect.isfunction(getattr(ctcgen, name)), name


def test_verify_and_simulate_after_every_submodule_import(tmp_path: Path) -> None:
    """In a fresh interpreter: importing the stages' modules leaves ``ctcgen.verify``
    and ``ctcgen.simulate`` the functions, and both run."""
    out = _run(f"""
        import inspect
        import ctcgen.commands.verify, ctcgen.commands.simulate
        from ctcgen.commands.verify import verify as verify_fn
        from ctcgen.commands.simulate import simulate as simulate_fn
        assert ctcgen.verify is verify_fn and ctcgen.simulate is simulate_fn
        ctcgen.build("examples/pendulum.yaml", {str(tmp_path / "p")!r})
        k = ctcgen.load({str(tmp_path / "p")!r})
        dyn = ctcgen.derive(ctcgen.load_description("examples/pendulum.yaml"))
        for _ in range(2):
            import ctcgen.commands.verify
            print("verify", ctcgen.verify(k, dyn, n=5).ok)
            import ctcgen.commands.simulate
            print("simulate", ctcgen.simulate(k, description="examples/pendulum.yaml").t.ndim)
    """)
    assert out.count("verify True") == 2 and out.count("simulate 1") == 2, out


def _python_api_block() -> str:
    """The first Python block of docs/python-api.md (its run-by comment names this test:
    tests/project/test_docs.py runs the docs' other blocks)."""
    text = (ROOT / "docs" / "python-api.md").read_text(encoding="utf-8")
    match = re.search(r"```python\n(.*?)```", text, re.DOTALL)
    assert match, "no ```python block in docs/python-api.md"
    return match.group(1)


def test_python_api_block_runs_as_written(tmp_path: Path,
                                             monkeypatch: pytest.MonkeyPatch) -> None:
    block = _python_api_block()
    # Only names the page itself says are the user's own are supplied here.
    placeholders = re.findall(r"(\w+)\(\) is yours", block)
    assert placeholders == ["read_sensors"]
    (tmp_path / "examples").symlink_to(ROOT / "examples")  # it writes generated/arm3 here
    monkeypatch.chdir(tmp_path)
    sensed = np.array([0.3, -0.2, 0.02])
    namespace: dict[str, object] = {"read_sensors": sensed.copy}
    exec(compile(block, "python-api.md", "exec"), namespace)  # noqa: S102 -- the docs' own code
    k, g = namespace["k"], namespace["g"]
    assert (k.nq, k.joint_names) == (3, ("yaw", "shoulder", "extend"))
    assert namespace["M"].shape == (3, 3) and namespace["U"].shape == (100, 3)
    zeros = np.zeros(3)
    want = k.computed_torque(g, sensed, zeros, zeros, zeros, zeros)
    np.testing.assert_allclose(namespace["u"], want, rtol=1e-12)
    manifest = json.loads((tmp_path / "generated" / "arm3" / "manifest.json").read_text())
    assert (manifest["name"], manifest["nq"]) == ("arm3", 3)  # where the page says


def test_build_result_has_a_short_repr(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import ctcgen

    monkeypatch.chdir(ROOT)
    result = ctcgen.build("examples/pendulum.yaml", tmp_path / "p", compile=False)
    text = repr(result)
    assert len(text) < 200, text
    assert "pendulum" in text and "nq=1" in text and "rebuilt=True" in text


def test_kernel_and_gains_pickle_into_a_spawned_process(built) -> None:
    """Process pools started with spawn pickle their arguments: a Kernel travels as its
    folder, Gains as kp and kv."""
    import multiprocessing
    import pickle
    from operator import methodcaller

    k = built("arm3")
    g = k.gains_from_settling_time([0.5, 0.5, 0.4])
    q = np.array([0.1, 0.2, 0.05])
    qd = np.array([0.3, -0.1, 0.2])
    g2 = pickle.loads(pickle.dumps(g))
    np.testing.assert_array_equal(g2.kp, g.kp)
    np.testing.assert_array_equal(g2.kv, g.kv)
    k2 = pickle.loads(pickle.dumps(k))
    assert k2.out_dir == Path(k.out_dir).resolve() and k2.joint_names == k.joint_names
    with multiprocessing.get_context("spawn").Pool(1) as pool:
        M = pool.apply(methodcaller("mass_matrix", q), (k,))
        u = pool.apply(methodcaller("computed_torque", g, q, qd, 0 * q, 0 * q, 0 * q), (k,))
        pid = pool.apply(os.getpid)
    assert pid != os.getpid()
    np.testing.assert_array_equal(M, k.mass_matrix(q))
    np.testing.assert_array_equal(u, k.computed_torque(g, q, qd, 0 * q, 0 * q, 0 * q))


def test_a_pickled_kernel_refuses_a_folder_rebuilt_since(tmp_path: Path,
                                                          monkeypatch: pytest.MonkeyPatch) -> None:
    import pickle

    import ctcgen

    monkeypatch.chdir(ROOT)
    ctcgen.build("examples/pendulum.yaml", tmp_path / "k")
    data = pickle.dumps(ctcgen.load(tmp_path / "k"))
    ctcgen.build("examples/pendulum.yaml", tmp_path / "k", precision="float")
    with pytest.raises(RuntimeError, match="rebuilt since this kernel was pickled"):
        pickle.loads(data)
