"""``--params runtime``: every function of the model reads pi from ``NAME_params_t``.

- with the description's pi (``NAME_params_default``, what a Kernel starts with) the
  runtime kernels equal the literal build's, to 1e-12 (normwise relative, per function);
- with the pi of a modified description (masses, centres of mass, inertia, friction,
  armature changed) they equal a literal build of that description, to 1e-10;
- ``NAME_params_add_payload`` equals the description with the payload as a fixed link;
- NULL pointers, bad body indices and masses give ERR_ARGUMENT; float builds work;
- the option is recorded (verify and simulate reuse it), the literal build is unchanged.
"""
from __future__ import annotations

import dataclasses
import math
import pickle
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import ctcgen
from ctcgen.cli import main
from ctcgen.commands.verify import sample_states, verify
from ctcgen.core.codes import RETURN_CODES
from ctcgen.description.loader import load_description
from ctcgen.description.robot import Joint, Link, RobotDescription
from ctcgen.description.yaml_format import to_yaml

from helpers import EXAMPLES, ROOT, at_root, numbers_only_cflags, require, require_tool

ERR_ARGUMENT = next(c.value for c in RETURN_CODES if c.name == "ERR_ARGUMENT")
URDF = "rrbot"  # examples/rrbot.urdf
ROBOTS = (*EXAMPLES, URDF)


def _path(name: str) -> Path:
    return ROOT / "examples" / (f"{name}.urdf" if name == URDF else f"{name}.yaml")


#: The functions :func:`_outputs` compares (``simulate`` brings the gains functions): a
#: build that serves only those comparisons builds just these (``functions=``, ``build
#: --functions``: the same numbers, bit for bit, without the derivatives, the adaptive
#: functions and the other laws, most of a build's derivation and compile). arm3's runtime
#: kernel is whole (every function's NULL-p check, the header's declarations), and so is
#: the double pendulum's (verify checks every function of a runtime build).
COMPARED = ("inverse_dynamics", "mass_matrix", "coriolis_matrix", "gravity_vector",
            "friction_force", "nonlinear_effects", "forward_dynamics", "computed_torque",
            "regressor", "regressor_sl", "base_regressor", "simulate")
WHOLE = ("arm3", "double_pendulum")


def _build(source: Path | str, out: Path, **options: Any) -> Any:
    """Build and load; at -O0 with one copy of the expression code (numbers_only_cflags:
    the same IEEE results as the default flags, which conftest's ``built`` uses for the
    literal kernels compared with here), without measuring resources.json (a second
    compile of NAME.c at -O2; this module reads numbers and headers only)."""
    with at_root(), pytest.MonkeyPatch.context() as mp:
        mp.setenv("CTCGEN_CFLAGS", numbers_only_cflags(load_description(source).name))
        ctcgen.build(source, out, force=True, resources=False, **options)
    return ctcgen.load(out)


class Kernels:
    """Literal and runtime kernels, built once per module per (robot, params, precision);
    the examples' literal ones are the session's (conftest's ``built``)."""

    def __init__(self, base: Path, built: Any):
        self.base, self.built = base, built
        self._cache: dict[tuple[str, str, str], Any] = {}

    def __call__(self, name: str, params: str = "runtime", precision: str = "double") -> Any:
        key = (name, params, precision)
        if params == "literal" and name in EXAMPLES:
            return self.built(name, precision)
        if key not in self._cache:
            self._cache[key] = _build(_path(name), self.base / "-".join(key), params=params,
                                      precision=precision,
                                      functions=None if name in WHOLE else COMPARED)
        return self._cache[key]


@pytest.fixture(scope="module")
def kernels(tmp_path_factory: pytest.TempPathFactory, built: Any) -> Kernels:
    return Kernels(tmp_path_factory.mktemp("runtime"), built)


def _outputs(k: Any, desc: RobotDescription, n: int = 24) -> dict[str, np.ndarray]:
    """Every array function of ``k`` (and the simulator) at ``n`` sampled states."""
    s = {key: v.astype(k.dtype) for key, v in sample_states(desc, n, seed=3).items()}
    g = k.gains_from_settling_time(np.linspace(0.5, 2.0, desc.nq))
    steps = 20
    ref = np.tile(s["q_ref"][:1], (steps + 1, 1))
    zero = np.zeros_like(ref)
    sim = k.simulate(g, s["q"][0], s["qd"][0], ref, zero, zero, dt=1e-3)
    return {
        "inverse_dynamics": k.inverse_dynamics(s["q"], s["qd"], s["qdd"]),
        "mass_matrix": k.mass_matrix(s["q"]),
        "coriolis_matrix": k.coriolis_matrix(s["q"], s["qd"]),
        "gravity_vector": k.gravity_vector(s["q"]),
        "friction_force": k.friction_force(s["qd"]),
        "nonlinear_effects": k.nonlinear_effects(s["q"], s["qd"]),
        "forward_dynamics": k.forward_dynamics(s["q"], s["qd"], s["u"]),
        "computed_torque": k.computed_torque(g, s["q"], s["qd"], s["q_ref"], s["qd_ref"],
                                             s["qdd_ref"]),
        "regressor": k.regressor(s["q"], s["qd"], s["qdd"]),
        "regressor_sl": k.regressor_sl(s["q"], s["qd"], s["qd_r"], s["qdd_r"]),
        "base_regressor": k.base_regressor(s["q"], s["qd"], s["qdd"]),
        "simulate_q": sim[1], "simulate_u": sim[3]}


def _assert_close(got: dict[str, np.ndarray], want: dict[str, np.ndarray], rtol: float,
                  where: str) -> None:
    """Per function, max |got - want| <= rtol max |want| (normwise); an output that is
    zero throughout must be zero to roundoff of the robot's scale."""
    assert set(got) == set(want)
    floor = max(float(np.max(np.abs(want["mass_matrix"]))), 1.0)
    for name in want:
        scale = float(np.max(np.abs(want[name])))
        err = float(np.max(np.abs(got[name].astype(float) - want[name].astype(float))))
        assert err <= rtol * (scale if scale > 0 else floor * 1e-3), \
            f"{where}: {name}: max error {err:.3g}, scale {scale:.3g}"


@pytest.mark.parametrize("name", ROBOTS)
def test_default_params_equal_the_literal_kernel(kernels: Kernels, name: str) -> None:
    """A runtime kernel starts with the description's pi and then equals the literal
    build, every function, to 1e-12."""
    rt, lit = kernels(name), kernels(name, "literal")
    desc = load_description(_path(name))
    np.testing.assert_array_equal(rt.params, lit.default_params)
    assert rt.manifest["options"]["params"] == "runtime"
    assert "params" not in lit.manifest["options"] and "runtime_params" not in lit.manifest
    _assert_close(_outputs(rt, desc), _outputs(lit, desc), 1e-12, name)


def modified(desc: RobotDescription) -> RobotDescription:
    """``desc`` with every massive link heavier, its centre of mass moved and its inertia
    scaled (so still physical), and every joint's friction and armature changed."""
    links = tuple(dataclasses.replace(
        lk, mass=1.3 * lk.mass, com=tuple(c + 0.01 * (k + 1) for k, c in enumerate(lk.com)),
        inertia=tuple(1.2 * x for x in lk.inertia)) if lk.mass > 0 else lk
        for lk in desc.links)
    joints = tuple(j if j.type == "fixed" else dataclasses.replace(
        j, viscous=0.3 + 0.1 * j.index, coulomb=0.2 + 0.05 * j.index,
        armature=0.01 * (j.index + 1)) for j in desc.joints)
    return dataclasses.replace(desc, links=links, joints=joints)


def with_payload(desc: RobotDescription, body: int, mass: float, com: tuple[float, ...],
                 inertia: tuple[float, ...]) -> RobotDescription:
    """``desc`` with a link ``payload`` fixed to body ``body``'s link (its frame: the
    same), carrying ``mass`` at ``com`` with ``inertia`` about it."""
    parent = desc.actuated[body].child
    link = Link("payload", mass, com, inertia)  # type: ignore[arg-type]
    joint = Joint("payload_mount", "fixed", parent, "payload", (0.0, 0.0, 0.0),
                  (0.0, 0.0, 0.0), (1.0, 0.0, 0.0), 0.0, 0.0, 0.0, math.inf, -math.inf,
                  math.inf, math.inf, -1)
    return dataclasses.replace(desc, links=(*desc.links, link), joints=(*desc.joints, joint))


def _write(desc: RobotDescription, path: Path) -> Path:
    path.write_text(to_yaml(desc), encoding="utf-8")
    return path


@pytest.mark.parametrize("name", ["arm3", URDF])
def test_identified_params_equal_a_rebuilt_kernel(kernels: Kernels, name: str,
                                                   tmp_path: Path) -> None:
    """The runtime kernel with the pi of a modified description equals a literal build of
    that description, to 1e-10; params_default brings the description's back."""
    rt = kernels(name)
    desc = load_description(_path(name))
    changed = load_description(_write(modified(desc), tmp_path / f"{name}_mod.yaml"))
    rebuilt = _build(tmp_path / f"{name}_mod.yaml", tmp_path / "rebuilt", functions=COMPARED)
    assert not np.allclose(rebuilt.default_params, rt.default_params)
    try:
        rt.params = rebuilt.default_params
        np.testing.assert_array_equal(rt.params, rebuilt.default_params)
        _assert_close(_outputs(rt, changed), _outputs(rebuilt, changed), 1e-10, name)
    finally:
        rt.params_default()
    np.testing.assert_array_equal(rt.params, rt.default_params)


def test_identified_pi_equals_the_kernel_rebuilt_from_the_identified_yaml(
        kernels: Kernels, tmp_path: Path) -> None:
    """The loop of issue 14 closed at run time: identify a log of a modified arm3
    against the example (consistent fit), load the identified pi into the runtime kernel,
    and it equals a literal build of IDENTIFIED.yaml to 1e-10."""
    require("cvxpy")
    from ctcgen.commands.logs import write_log

    rt = kernels("arm3")
    desc = load_description(_path("arm3"))
    true = _build(_write(modified(desc), tmp_path / "true.yaml"), tmp_path / "true",
                  functions=("inverse_dynamics",))
    t = np.arange(0.0, 4.0, 2e-3)
    w = 2 * np.pi * 0.25 * np.arange(1, 4)
    phase = np.arange(desc.nq)[:, None] + np.arange(1, 4)[None, :]
    q = np.stack([0.3 * np.sin(np.outer(t, w) + phase[j]).sum(axis=1) for j in range(3)],
                 axis=1) * np.array([1.0, 1.0, 0.2]) + np.array([0.0, 0.0, 0.1])
    qd = np.gradient(q, t, axis=0)
    qdd = np.gradient(qd, t, axis=0)  # any smooth states do: u is computed from them
    write_log(tmp_path / "log.csv", desc.joint_names, t, q, true.inverse_dynamics(q, qd, qdd),
              qd, qdd)
    r = ctcgen.identify(desc, [tmp_path / "log.csv"])
    assert r.description.joint_names == desc.joint_names
    r.write_yaml(tmp_path / "identified.yaml")
    rebuilt = _build(tmp_path / "identified.yaml", tmp_path / "identified", functions=COMPARED)
    np.testing.assert_allclose(rebuilt.default_params, r.pi, rtol=1e-9, atol=1e-12)
    try:
        rt.params = r.pi
        identified = load_description(tmp_path / "identified.yaml")
        _assert_close(_outputs(rt, identified), _outputs(rebuilt, identified), 1e-10, "arm3")
    finally:
        rt.params_default()


def test_payload_equals_a_fixed_link(kernels: Kernels, tmp_path: Path) -> None:
    """add_payload (Python and C) equals the description with the payload fixed to the
    body, to 1e-10; two payloads add up."""
    rt = kernels("arm3")
    desc = load_description(_path("arm3"))
    mass, com = 0.7, (0.05, -0.02, 0.12)
    inertia = (2e-3, 3e-3, 1.5e-3, 1e-4, -2e-4, 5e-5)
    loaded = load_description(_write(with_payload(desc, 2, mass, com, inertia),
                                     tmp_path / "payload.yaml"))
    rebuilt = _build(tmp_path / "payload.yaml", tmp_path / "payload", functions=COMPARED)
    try:
        rt.add_payload(2, mass, com, inertia)
        np.testing.assert_allclose(rt.params, rebuilt.default_params, rtol=1e-13, atol=1e-15)
        _assert_close(_outputs(rt, loaded), _outputs(rebuilt, loaded), 1e-10, "payload")
        rt.params_default()
        link = desc.actuated[2].child
        rt.add_payload(link, mass / 2, com, tuple(x / 2 for x in inertia))  # by link name
        rt.add_payload(2, mass / 2, com, tuple(x / 2 for x in inertia))
        np.testing.assert_allclose(rt.params, rebuilt.default_params, rtol=1e-13, atol=1e-15)
    finally:
        rt.params_default()


def test_bad_arguments_give_err_argument(kernels: Kernels) -> None:
    """NULL p (every function that takes it), a bad body index or mass: ERR_ARGUMENT, p
    unchanged."""
    rt = kernels("arm3")
    ffi, lib, name, nq = rt._ffi, rt._lib, rt.name, rt.nq
    q = ffi.new("double[]", nq)
    out = ffi.new("double[]", nq * 13 * nq)
    g = ffi.new(f"{name}_gains_t *")
    r = ffi.new(f"{name}_robust_t *")
    for fn in rt.manifest["functions"]:
        if not fn["args"] or fn["args"][0]["shape"] != "params":
            assert fn["name"] in ("gains_from_settling_time", "default_gains", "robust_default",
                                  "default_adaptive")
            continue
        args: list[Any] = [ffi.NULL]
        for a in fn["args"][1:]:
            args.append(g if a["shape"] == "gains" else r if a["shape"] == "robust" else
                        ffi.new(f"{name}_adaptive_t *") if a["shape"] == "adaptive" else
                        ffi.new(f"{name}_sim_options_t *") if a["shape"] == "options" else
                        out if a["direction"] == "out" else q)
        assert getattr(lib, f"{name}_{fn['name']}")(*args) == ERR_ARGUMENT, fn["name"]
    assert lib.arm3_params_default(ffi.NULL) == ERR_ARGUMENT
    com, inertia = ffi.new("double[3]"), ffi.new("double[6]")
    before = rt.params.copy()
    for body, mass in ((-1, 1.0), (nq, 1.0), (0, -1.0), (0, math.nan), (0, math.inf)):
        assert lib.arm3_params_add_payload(rt._p_struct, body, mass, com, inertia) == \
            ERR_ARGUMENT, (body, mass)
    assert lib.arm3_params_add_payload(ffi.NULL, 0, 1.0, com, inertia) == ERR_ARGUMENT
    assert lib.arm3_params_add_payload(rt._p_struct, 0, 1.0, ffi.NULL, inertia) == ERR_ARGUMENT
    np.testing.assert_array_equal(rt.params, before)


def test_python_api(kernels: Kernels) -> None:
    """k.params is a settable view passed to every call, bound calls included; bad shapes
    and bodies are ValueErrors; a literal kernel says how to get runtime parameters."""
    rt, lit = kernels("arm3"), kernels("arm3", "literal")
    rng = np.random.default_rng(0)
    q, qd, qdd = rng.normal(size=(3, rt.nq))
    bound = rt.bind("inverse_dynamics", q, qd, qdd)
    u0 = bound().copy()
    try:
        rt.params[:] = 2 * rt.default_params  # u is linear in pi
        np.testing.assert_allclose(bound(), 2 * u0, rtol=1e-13)
        np.testing.assert_allclose(rt.inverse_dynamics(q, qd, qdd), 2 * u0, rtol=1e-13)
        np.testing.assert_allclose(rt.inverse_dynamics(q[None], qd[None], qdd[None])[0],
                                   2 * u0, rtol=1e-13)  # the batch passes p too
        rt.params = list(3 * rt.default_params)
        np.testing.assert_allclose(bound(), 3 * u0, rtol=1e-13)
        Q, QD, QDD = (np.ascontiguousarray(np.stack([x, x])) for x in (q, qd, qdd))
        np.testing.assert_allclose(rt.bind("inverse_dynamics", Q, QD, QDD)(),
                                   [3 * u0, 3 * u0], rtol=1e-13)  # a bound batch too
        np.testing.assert_allclose(rt.regressor(q, qd, qdd) @ rt.params, 3 * u0, rtol=1e-12)
        for bad in (rt.params[:-1], np.zeros((2, len(rt.params))), ["a"] * len(rt.params)):
            with pytest.raises(ValueError, match="params: pi must"):
                rt.params = bad
        with pytest.raises(ValueError, match="add_payload: body"):
            rt.add_payload(rt.nq, 1.0)
        with pytest.raises(ValueError, match="add_payload: no body"):
            rt.add_payload("nowhere", 1.0)
        with pytest.raises(ValueError, match="add_payload: com"):
            rt.add_payload(0, 1.0, com=(0.0, 0.0))
        with pytest.raises(ValueError, match="add_payload: mass"):
            rt.add_payload(0, -1.0)
        np.testing.assert_array_equal(rt.params, 3 * rt.default_params)
    finally:
        rt.params_default()
    np.testing.assert_array_equal(bound(), u0)
    rt.params[0] += 1.0  # a pickled kernel keeps its parameters
    try:
        np.testing.assert_array_equal(pickle.loads(pickle.dumps(rt)).params, rt.params)
    finally:
        rt.params_default()
    for what in ("params", "params_default", "add_payload"):
        with pytest.raises(AttributeError, match="--params runtime"):
            attr = getattr(lit, what)
            attr() if what == "params_default" else attr(0, 1.0)
    assert not hasattr(lit, "params") and not lit.runtime_params
    with pytest.raises(ValueError, match="plant must be a --params literal"):
        z = np.zeros((3, rt.nq))
        rt.simulate(rt.default_gains(), q, qd, z, z, z, dt=1e-3, plant=rt)


def test_float_precision(kernels: Kernels) -> None:
    """A float runtime build equals the float literal build (same operations up to the
    parameters' order: float roundoff) and follows its params."""
    rt, lit = kernels("hand", precision="float"), kernels("hand", "literal", "float")
    desc = load_description(_path("hand"))
    assert rt.params.dtype == np.float32
    got, want = _outputs(rt, desc), _outputs(lit, desc)
    for name in ("inverse_dynamics", "mass_matrix", "computed_torque", "forward_dynamics"):
        scale = float(np.max(np.abs(want[name])))
        assert float(np.max(np.abs(got[name] - want[name]))) <= 1e-4 * scale, name


def test_verify_and_recorded_option(kernels: Kernels, tmp_path: Path,
                                    capsys: pytest.CaptureFixture[str],
                                    monkeypatch: pytest.MonkeyPatch) -> None:
    """verify passes on a runtime build (at the default params); verify and simulate
    reuse the recorded --params; bad values and the Lagrangian are usage errors. (The
    command's build compiles at numbers_only_cflags, as the module's builds do.)"""
    rt = kernels("double_pendulum")
    desc = load_description(_path("double_pendulum"))
    assert verify(rt, desc, n=20, policy="numeric").ok
    source = str(_path("double_pendulum"))
    out = tmp_path / "dp"
    monkeypatch.setenv("CTCGEN_CFLAGS", numbers_only_cflags("double_pendulum"))
    assert main(["build", source, "-o", str(out), "--params", "runtime", "--no-resources",
                 "-q"]) == 0
    assert main(["verify", source, "-o", str(out), "-n", "5", "-q",
                 "--reference", "numeric"]) == 0
    assert ctcgen.load(out).runtime_params
    capsys.readouterr()
    assert main(["verify", source, "-o", str(out), "-n", "5", "--params", "literal",
                 "--reference", "numeric"]) == 0
    assert "--params literal differs from the build's runtime" in capsys.readouterr().err
    assert not ctcgen.load(out).runtime_params
    with pytest.raises(SystemExit) as exc:
        main(["build", source, "-o", str(out), "--params", "foo"])
    assert exc.value.code == 2
    assert main(["build", source, "-o", str(tmp_path / "lag"), "--params", "runtime",
                 "--formulation", "lagrangian", "-q"]) == 2
    assert "needs the recursive formulation" in capsys.readouterr().err


def test_header_documents_the_parameters(kernels: Kernels) -> None:
    """The header declares the struct (one field per name of pi, in order), the two
    helpers, and p first in every function of the model."""
    rt = kernels("arm3")
    header = (rt.out_dir / "arm3.h").read_text()
    fields = [f["c_name"] for f in rt.manifest["runtime_params"]["fields"]]
    assert len(fields) == rt.sizes["np"] == 13 * rt.nq
    body = header[header.index("typedef struct {\n  /* 0: body"):header.index("} arm3_params_t;")]
    assert [ln.split()[1].rstrip(";") for ln in body.splitlines()
            if ln.startswith("  double ")] == fields
    assert "int arm3_params_default(arm3_params_t *p);" in header
    assert "int arm3_params_add_payload(arm3_params_t *p, int body_index" in header
    for fn in rt.manifest["functions"]:
        if fn["name"] not in ("gains_from_settling_time", "default_gains", "robust_default",
                              "default_adaptive"):
            assert f"int arm3_{fn['name']}(const arm3_params_t *p," in header, fn["name"]
    assert max(len(ln) for ln in header.splitlines()) <= 100
    for doc in header.split("/**")[1:]:  # each doc's @param descriptions in one column
        params = [ln for ln in doc.split("*/")[0].splitlines() if "@param[" in ln]
        assert len({len(ln) - len(ln.split(maxsplit=3)[-1]) for ln in params}) <= 1, params


@pytest.fixture(scope="module")
def runtime_sources(tmp_path_factory: pytest.TempPathFactory, kernels: Kernels):
    """``runtime_sources(precision)``: the sources of arm3's runtime build, once per
    precision for both compilers: in double the module's compiled runtime kernel's (the C
    does not depend on the extension's flags), in float generated (read-only: the objects
    go elsewhere)."""
    cache: dict[str, Path] = {}

    def get(precision: str) -> Path:
        if precision == "double":
            return Path(kernels("arm3").out_dir)
        if precision not in cache:
            out = tmp_path_factory.mktemp(f"runtime-{precision}") / "arm3"
            with at_root():
                ctcgen.build("examples/arm3.yaml", out, precision=precision,
                             params="runtime", compile=False, force=True, resources=False)
            cache[precision] = out
        return cache[precision]

    return get


@pytest.mark.parametrize("precision", ["double", "float"])
@pytest.mark.parametrize("cc", ["gcc", "clang"])
def test_runtime_c_compiles_strictly(cc: str, precision: str, tmp_path: Path,
                                     runtime_sources) -> None:
    """NAME.c and NAME_sim.c of a runtime build compile with every warning an error, need
    only libm (no malloc) and export just the API, the two parameter helpers included."""
    import json
    import subprocess

    require_tool(cc, "nm")
    out = runtime_sources(precision)
    manifest = json.loads((out / "manifest.json").read_text())
    api = {f["c_name"] for f in manifest["functions"]}
    helpers = {"arm3_params_default", "arm3_params_add_payload"}
    libm = {"sin", "cos", "sqrt", "fabs", "memset", "memcpy"}
    libm |= {f + "f" for f in libm}
    flags = ["-std=c99", "-O2", "-Wall", "-Wextra", "-Wpedantic", "-Wshadow", "-Wconversion",
             "-Werror", *(["-Wdouble-promotion"] if precision == "float" else [])]
    for unit in ("arm3.c", "arm3_sim.c"):
        obj = tmp_path / f"{unit}.o"
        proc = subprocess.run([cc, *flags, "-I", str(out), "-c", str(out / unit), "-o",
                               str(obj)], capture_output=True, text=True)
        assert proc.returncode == 0, f"{unit}: {proc.stderr}"
        nm = subprocess.run(["nm", "-u", str(obj)], capture_output=True, text=True,
                            check=True).stdout.split()
        undefined = {s for s in nm if s != "U"} - {"_GLOBAL_OFFSET_TABLE_"}
        assert undefined <= libm | api, f"{unit}: {sorted(undefined - libm - api)}"
        defined = set(subprocess.run(["nm", "-g", "--defined-only", str(obj)],
                                     capture_output=True, text=True,
                                     check=True).stdout.split()[2::3])
        want = {f["c_name"] for f in manifest["functions"] if f["c_file"] == unit}
        assert defined == (want | helpers if unit == "arm3.c" else want), unit
