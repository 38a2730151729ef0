"""The Python API as documented: public names that stay what they are, the README's
Python block, and objects that are pleasant in a REPL and in process pools."""
from __future__ import annotations

import importlib
import inspect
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
    "build": ("ctcgen.pipeline", "build"),
    "load": ("ctcgen.bindings.kernel", "load_kernel"),
    "load_description": ("ctcgen.description", "load_description"),
    "derive": ("ctcgen.dynamics", "derive"),
    "gains": ("ctcgen.control", "gains"),
    "verify": ("ctcgen.verify", "verify"),
    "simulate": ("ctcgen.simulate", "simulate"),
    "load_scenario": ("ctcgen.scenario", "load_scenario"),
    "excite": ("ctcgen.excite", "excite"),
    "identify": ("ctcgen.identify", "identify"),
    "tune": ("ctcgen.tune", "tune"),
}


def _run(code: str) -> str:
    """Run ``code`` in a fresh interpreter (so no earlier import has bound anything)."""
    proc = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True,
                          text=True, cwd=ROOT, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return proc.stdout


def _calls(obj: object, module: str, attr: str) -> bool:
    """``obj`` is the function, or the callable submodule whose namesake function it is."""
    function = getattr(importlib.import_module(module), attr)
    return obj is function or (callable(obj) and inspect.unwrap(obj) is function)


def test_every_public_name_is_its_function_before_and_after_every_import() -> None:
    import ctcgen

    assert set(PUBLIC) <= set(ctcgen.__all__)
    for name, (module, attr) in PUBLIC.items():  # first use, lazily
        assert _calls(getattr(ctcgen, name), module, attr), name
    for info in pkgutil.walk_packages(ctcgen.__path__, "ctcgen."):  # every submodule
        importlib.import_module(info.name)
    for _ in range(2):
        for name, (module, attr) in PUBLIC.items():
            assert _calls(getattr(ctcgen, name), module, attr), name
            # the import statement itself: it may bind the submodule instead of the function
            exec(f"from ctcgen import {name} as obj", ns := {})  # noqa: S102 -- our own text
            assert _calls(ns["obj"], module, attr), name


def test_verify_and_simulate_survive_their_submodule_imports(tmp_path: Path) -> None:
    """The original failure: the first ``import ctcgen.verify`` (explicit, or inside
    ctcgen) replaced the function by the module, and calling it raised TypeError."""
    out = _run(f"""
        import inspect, sys
        import ctcgen.verify, ctcgen.simulate
        from ctcgen.verify import verify as verify_fn
        from ctcgen.simulate import simulate as simulate_fn
        import ctcgen.simulate as sim_module
        assert sim_module is sys.modules["ctcgen.simulate"] and hasattr(sim_module, "plot")
        assert inspect.signature(ctcgen.verify) == inspect.signature(verify_fn)
        assert inspect.signature(ctcgen.simulate) == inspect.signature(simulate_fn)
        ctcgen.build("examples/pendulum.yaml", {str(tmp_path / "p")!r})
        k = ctcgen.load({str(tmp_path / "p")!r})
        dyn = ctcgen.derive(ctcgen.load_description("examples/pendulum.yaml"))
        for _ in range(2):
            import ctcgen.verify
            print("verify", ctcgen.verify(k, dyn, n=5).ok)
            import ctcgen.simulate
            print("simulate", ctcgen.simulate(k, description="examples/pendulum.yaml").t.ndim)
    """)
    assert out.count("verify True") == 2 and out.count("simulate 1") == 2, out


def test_monkeypatching_the_submodule_still_works(monkeypatch: pytest.MonkeyPatch) -> None:
    import ctcgen
    import ctcgen.verify

    seen = []
    monkeypatch.setattr("ctcgen.verify.verify", lambda *a, **k: seen.append(a) or "patched")
    assert ctcgen.verify(1, 2) == "patched" and seen == [(1, 2)]


def _readme_python_block() -> str:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    section = text.split("## The Python API", 1)[1]
    match = re.search(r"```python\n(.*?)```", section, re.DOTALL)
    assert match, "no ```python block in README's 'The Python API'"
    return match.group(1)


def test_readme_python_block_runs_as_written(tmp_path: Path,
                                             monkeypatch: pytest.MonkeyPatch) -> None:
    block = _readme_python_block()
    # Only names the README itself says are the user's own are supplied here.
    placeholders = re.findall(r"(\w+)\(\) is yours", block)
    assert placeholders == ["read_sensors"]
    (tmp_path / "examples").symlink_to(ROOT / "examples")  # it writes generated/arm3 here
    monkeypatch.chdir(tmp_path)
    sensed = np.array([0.3, -0.2, 0.02])
    namespace: dict[str, object] = {"read_sensors": sensed.copy}
    exec(compile(block, "README.md", "exec"), namespace)  # noqa: S102 -- the README's own code
    k, g = namespace["k"], namespace["g"]
    assert (k.nq, k.joint_names) == (3, ("yaw", "shoulder", "extend"))
    assert namespace["M"].shape == (3, 3) and namespace["U"].shape == (100, 3)
    zeros = np.zeros(3)
    want = k.computed_torque(g, sensed, zeros, zeros, zeros, zeros)
    np.testing.assert_allclose(namespace["u"], want, rtol=1e-12)
    assert (tmp_path / "generated" / "arm3" / "manifest.json").is_file()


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
