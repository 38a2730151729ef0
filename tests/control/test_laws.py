"""The laws that bring their own kernel function (ctcgen.control.laws: pd_gravity,
feedforward): C against the numeric Newton-Euler reference, the closed loop on the
pendulum and arm3, the firmware host build with each."""
from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np
import pytest

from ctcgen.control.laws import LAWS
from ctcgen.description import load_description
from ctcgen.model.reference import NumericReference

from helpers import ROOT, build_sources

NEW = [law for law in LAWS if law.function_entry is not None]
IDS = [law.name for law in NEW]


def _states(kernel, n: int, seed: int) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    nq = kernel.nq
    return {k: rng.uniform(-s, s, (n, nq)) for k, s in
            (("q", np.pi), ("qd", 2.0), ("q_ref", np.pi), ("qd_ref", 2.0), ("qdd_ref", 5.0))}


@pytest.mark.parametrize("law", NEW, ids=IDS)
@pytest.mark.parametrize("name", ["pendulum", "arm3"])
def test_c_matches_numeric_reference(built, law, name: str) -> None:
    """Each law's C (the Kernel's array method) against its formula on the numeric
    Newton-Euler reference, rtol 1e-9 (atol 1e-9 times the effort scale)."""
    kernel = built(name)
    ref = NumericReference(load_description(ROOT / "examples" / f"{name}.yaml"))
    g = kernel.default_gains()
    x = _states(kernel, 50, 7)
    method = getattr(kernel, law.function)
    args = [a[0] for a in law.function_entry.args if a[1] == "in" and a[2] != "gains"]
    got = np.array([method(g, *(x[a][i] for a in args)) for i in range(50)])
    want = law.function_entry.reference(ref, {**x, "kp": np.asarray(g.kp), "kv": np.asarray(g.kv)})
    scale = np.max(np.abs(want))
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-9 * scale)
    # and the formula is what it says: not the plain law (u differs where qdd_ref does)
    ct = np.array([kernel.computed_torque(g, *(x[a][i] for a in
                   ("q", "qd", "q_ref", "qd_ref", "qdd_ref"))) for i in range(50)])
    assert np.max(np.abs(ct - got)) > 1e-3 * scale


@pytest.mark.parametrize("law", NEW, ids=IDS)
@pytest.mark.parametrize("name", ["pendulum", "arm3"])
def test_closed_loop_settles_to_a_set_point(built, law, name: str) -> None:
    """From rest at 0 to a set point 0.3 (rad or m) per joint, on the model itself: the
    error after eight settling times is below 2 % of the step plus, for a law that
    compensates friction at the reference only (feedforward: u_f(qd_ref) = 0 at a set
    point), the dead band Coulomb friction leaves a PD, coulomb_i / (M0_ii kp_i)."""
    kernel = built(name)
    nq, dt, n = kernel.nq, 0.001, 4000
    t_s = np.full(nq, 0.5)
    g = kernel.gains_from_settling_time(t_s)
    q_ref = np.full((n + 1, nq), 0.3)
    zero = np.zeros((n + 1, nq))
    _t, q, _qd, u = kernel.simulate(g, np.zeros(nq), np.zeros(nq), q_ref, zero, zero,
                                    dt=dt, control_every=1, law=law.name)
    assert np.all(np.isfinite(q))
    band = np.zeros(nq)
    if law.name == "feedforward":
        coulomb = np.array([j["coulomb"] for j in kernel.manifest["joints"]])
        band = coulomb / (np.diag(kernel.mass_matrix(q_ref[0])) * np.asarray(g.kp))
    assert np.all(np.abs(q[-1] - 0.3) < 0.02 * 0.3 + band), (q[-1], band)
    # u[0] is the law at the start: check it against the Kernel method
    args = {"q": np.zeros(nq), "qd": np.zeros(nq), "q_ref": q_ref[0], "qd_ref": zero[0],
            "qdd_ref": zero[0]}
    names = [a[0] for a in law.function_entry.args if a[1] == "in" and a[2] != "gains"]
    np.testing.assert_allclose(u[0], getattr(kernel, law.function)(g, *(args[a] for a in names)),
                               rtol=1e-12)


@pytest.mark.parametrize("law", NEW, ids=IDS)
def test_firmware_host_build(law, tmp_path: Path) -> None:
    """make host LAW=<law>: the example compiles warning-free and its step settles."""
    out = build_sources("pendulum", tmp_path / "pendulum")
    flags = "-std=c99 -O2 -Wall -Wextra -Wpedantic -Wshadow -Wconversion -Werror"
    proc = subprocess.run(["make", "-C", str(out / "firmware"), "host",
                           f"LAW={law.macro.removeprefix('LAW_')}", f"CFLAGS={flags}"],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "largest |q - q_ref|" in proc.stdout


def test_each_law_is_one_unit() -> None:
    """Every registered law has its firmware hook, a unique C value in order, a loop call
    (or extra state), and a scenario / --law name the scenario reader accepts."""
    from ctcgen.codegen.functions import BY_NAME
    from ctcgen.commands.scenario import LAWS as SCENARIO_LAWS
    from ctcgen.commands.scenario import law_problem

    assert [law.value for law in LAWS] == list(range(len(LAWS)))
    assert SCENARIO_LAWS == tuple(law.name for law in LAWS)
    for law in LAWS:
        assert (ROOT / "templates" / law.firmware).is_file(), law.firmware
        assert law.function in BY_NAME, law.function
        assert bool(law.call)
        assert law_problem(law.name) is None
    for law in NEW:  # a law that brings its function: an array method and a verify row
        fn = BY_NAME[law.function]
        assert fn.python == "array" and fn.verify == "states" and fn.reference is not None
    assert "pd_gravity" in (law_problem("pd_gravit") or "")  # the close match is offered


def test_simulate_compares_the_laws(tmp_path: Path, capsys) -> None:
    """ctcgen simulate --law computed_torque,pd_gravity,feedforward on the note's pendulum:
    one summary per law and the table; on one joint (M constant) pd_gravity's error loop is
    the plain law's, so its step settles in the same time; feedforward's differs (gravity
    compensated at the reference)."""
    import json

    from ctcgen.cli.app import main

    from helpers import at_root

    out = tmp_path / "summary.json"
    with at_root():
        rc = main(["simulate", "examples/pendulum.yaml", "-s", "examples/pendulum_scenario.yaml",
                   "-o", str(tmp_path / "pendulum"), "--law",
                   "computed_torque,pd_gravity,feedforward", "--json", str(out), "-q"])
    assert rc == 0
    assert "compared: computed_torque, pd_gravity, feedforward" in capsys.readouterr().out
    runs = {r["run"]["law"]: r["joints"][0]["steps"] for r in json.loads(out.read_text())["laws"]}
    ct, pd, ff = (np.array([s["settling_time"] for s in runs[k]])
                  for k in ("computed_torque", "pd_gravity", "feedforward"))
    np.testing.assert_allclose(pd, ct, rtol=1e-6)
    assert ff[0] > 1.5 * ct[0] and ff[1] < ct[1]  # up: against gravity's gradient; down: with it
