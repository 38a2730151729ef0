"""Kernel speed against Pinocchio's C++ library, generation time, and Python overhead.

    pip install pin example-robot-data cmeel-eigen
    python bench/perf.py [--robots panda7 panda ur5 allegro] [--states 1000] [--batches 31]
                         [--clones all|avx|none]

For each robot it builds our kernels (double, default flags), builds Pinocchio's model
from the same URDF in Python and serializes it, then compiles one C++ driver (g++ -O2)
that links Pinocchio from the pip wheel (`libpinocchio_default`, Eigen from cmeel-eigen)
and our generated C as the Python extension compiles it (NAME_ext.c, i.e. NAME.c with the
x86-64 speed-ups, gcc -O2 -std=c99), evaluates both over the same pool of random states
and prints ns/call (median, min, max over batches) and our/Pinocchio ratios.

On x86-64 that C carries AVX-512 and AVX clones of its expression code, one picked at load
time for the processor; `--clones avx` or `--clones none` times the others (the Pinocchio
wheel is what pip installs, whatever its build flags).

`panda7` is the Panda arm with its two finger joints made fixed (7 DOF). Pinocchio's
`crba` fills only the upper triangle of M; ours writes the full matrix (timed as is).
Our inverse dynamics and control law include the URDF's joint friction; Pinocchio has none.
"""
from __future__ import annotations

import argparse
import dataclasses
import importlib.metadata
import json
import os
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

ROBOTS = {
    "panda7": ("panda_description/urdf/panda.urdf", "independent", True),
    "panda": ("panda_description/urdf/panda.urdf", "independent", False),
    "ur5": ("ur_description/urdf/ur5_robot.urdf", "reject", False),
    "allegro": ("allegro_hand_description/urdf/allegro_right_hand.urdf", "reject", False),
}
PAIRS = [  # (ours, Pinocchio's, target of issue 5); alternatives: Pinocchio's conventions
    ("computed_torque", ["rnea"], 0.2), ("inverse_dynamics", ["rnea#2"], 0.2),
    ("mass_matrix", ["crba_world", "crba"], 0.3),
    ("gravity_vector", ["computeGeneralizedGravity"], 0.3),
    ("coriolis_matrix", ["computeCoriolisMatrix"], 0.2),
    ("forward_dynamics", ["aba_world", "aba"], 0.3),
    ("nonlinear_effects", ["nonLinearEffects"], None),
]


def stats(ns: np.ndarray) -> tuple[float, float, float]:
    return float(np.median(ns)), float(np.min(ns)), float(np.max(ns))


def speed_rows(batches_ns: dict[str, np.ndarray]) -> list[dict]:
    """Per pair: our and Pinocchio's ns/call and the median of the per-batch ratios
    (batches were interleaved). Where Pinocchio has two conventions, the faster one
    (by median) is the peer."""
    rows = []
    for ours, peers, target in PAIRS:
        options = []
        for k, peer in enumerate(peers):
            mine = batches_ns[ours if k == 0 else f"{ours}#2"]
            theirs = batches_ns[peer]
            options.append((float(np.median(theirs)), peer, mine, theirs))
        _, peer, mine, theirs = min(options, key=lambda o: o[0])
        rows.append({"ours": ours, "peer": peer.replace("#2", "").replace("_world", " (WORLD)"),
                     "ours_ns": stats(mine), "peer_ns": stats(theirs),
                     "ratio": float(np.median(mine / theirs)), "target": target,
                     "alternatives": {o[1]: o[0] for o in options}})
    return rows

DRIVER = r"""
#include <pinocchio/multibody.hpp>
#include <pinocchio/serialization.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/compute-all-terms.hpp>
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <vector>
extern "C" {
#include "@NAME@.h"
}
using Clock = std::chrono::steady_clock;
static volatile double sink;

/* Times f over the pool `batches` times (after one warm-up pass) and prints every
 * batch's ns per call, so that the caller can pair batches of two functions. */
template <class F> void timeit(const char *name, int n, int batches, F f,
                               std::vector<std::vector<double>> *log = nullptr) {
  (void)log;
  std::printf("%s", name);
  for (int b = -1; b < batches; ++b) {
    auto t0 = Clock::now();
    for (int i = 0; i < n; ++i) f(i);
    auto t1 = Clock::now();
    if (b >= 0) std::printf(" %.3f", std::chrono::duration<double, std::nano>(t1 - t0).count() / n);
  }
  std::printf("\n");
}

/* Interleaves the batches of two functions (a, b, a, b, ...) so that a burst of machine
 * noise hits both alike; prints both as timeit does. */
template <class F, class G> void pair(const char *na, F fa, const char *nb, G fb, int n,
                                      int batches) {
  std::vector<double> ta, tb;
  for (int b = -1; b < batches; ++b) {
    auto t0 = Clock::now();
    for (int i = 0; i < n; ++i) fa(i);
    auto t1 = Clock::now();
    for (int i = 0; i < n; ++i) fb(i);
    auto t2 = Clock::now();
    if (b >= 0) {
      ta.push_back(std::chrono::duration<double, std::nano>(t1 - t0).count() / n);
      tb.push_back(std::chrono::duration<double, std::nano>(t2 - t1).count() / n);
    }
  }
  std::printf("%s", na);
  for (double t : ta) std::printf(" %.3f", t);
  std::printf("\n%s", nb);
  for (double t : tb) std::printf(" %.3f", t);
  std::printf("\n");
}

int main(int argc, char **argv) {
  pinocchio::Model model;
  model.loadFromBinary(argv[1]);
  pinocchio::Data data(model);
  const int n = std::atoi(argv[3]), batches = std::atoi(argv[4]);
  const int nq = @NAME_UPPER@_NQ, pq = model.nq, nv = model.nv;
  std::ifstream in(argv[2], std::ios::binary);
  auto read = [&](int rows, int cols) {
    std::vector<double> v((size_t)rows * cols);
    in.read(reinterpret_cast<char *>(v.data()), v.size() * sizeof(double));
    return v;
  };
  std::vector<double> q = read(n, nq), qd = read(n, nq), qdd = read(n, nq), u = read(n, nq);
  std::vector<double> Q = read(n, pq), V = read(n, nv), A = read(n, nv), T = read(n, nv);
  std::vector<Eigen::VectorXd> Qs, Vs, As, Ts;
  for (int i = 0; i < n; ++i) {
    Qs.push_back(Eigen::Map<Eigen::VectorXd>(&Q[(size_t)i * pq], pq));
    Vs.push_back(Eigen::Map<Eigen::VectorXd>(&V[(size_t)i * nv], nv));
    As.push_back(Eigen::Map<Eigen::VectorXd>(&A[(size_t)i * nv], nv));
    Ts.push_back(Eigen::Map<Eigen::VectorXd>(&T[(size_t)i * nv], nv));
  }
  double out[nq * nq];
  @NAME@_gains_t g;
  @NAME@_default_gains(&g);
  const double *Z = qdd.data();
  auto ct = [&](int i) {
    @NAME@_computed_torque(&g, &q[i * nq], &qd[i * nq], &u[i * nq], &qd[i * nq], &qdd[i * nq], out);
    sink = out[0]; };
  auto id = [&](int i) {
    @NAME@_inverse_dynamics(&q[i * nq], &qd[i * nq], &qdd[i * nq], out); sink = out[0]; };
  auto mm = [&](int i) { @NAME@_mass_matrix(&q[i * nq], out); sink = out[0]; };
  auto gv = [&](int i) { @NAME@_gravity_vector(&q[i * nq], out); sink = out[0]; };
  auto cm = [&](int i) { @NAME@_coriolis_matrix(&q[i * nq], &qd[i * nq], out); sink = out[0]; };
  auto fd = [&](int i) {
    @NAME@_forward_dynamics(&q[i * nq], &qd[i * nq], &u[i * nq], out); sink = out[0]; };
  auto ne = [&](int i) { @NAME@_nonlinear_effects(&q[i * nq], &qd[i * nq], out); sink = out[0]; };
  auto rnea = [&](int i) { sink = pinocchio::rnea(model, data, Qs[i], Vs[i], As[i])[0]; };
  auto crba = [&](int i) { sink = pinocchio::crba(model, data, Qs[i])(0, 0); };
  auto crbaw = [&](int i) {
    sink = pinocchio::crba(model, data, Qs[i], pinocchio::Convention::WORLD)(0, 0); };
  auto grav = [&](int i) { sink = pinocchio::computeGeneralizedGravity(model, data, Qs[i])[0]; };
  auto cor = [&](int i) {
    sink = pinocchio::computeCoriolisMatrix(model, data, Qs[i], Vs[i])(0, 0); };
  auto aba = [&](int i) { sink = pinocchio::aba(model, data, Qs[i], Vs[i], Ts[i])[0]; };
  auto abaw = [&](int i) {
    sink = pinocchio::aba(model, data, Qs[i], Vs[i], Ts[i], pinocchio::Convention::WORLD)[0]; };
  auto nle = [&](int i) { sink = pinocchio::nonLinearEffects(model, data, Qs[i], Vs[i])[0]; };
  pair("computed_torque", ct, "rnea", rnea, n, batches);
  pair("inverse_dynamics", id, "rnea#2", rnea, n, batches);
  pair("mass_matrix", mm, "crba_world", crbaw, n, batches);
  pair("mass_matrix#2", mm, "crba", crba, n, batches);
  pair("gravity_vector", gv, "computeGeneralizedGravity", grav, n, batches);
  pair("coriolis_matrix", cm, "computeCoriolisMatrix", cor, n, batches);
  pair("forward_dynamics", fd, "aba_world", abaw, n, batches);
  pair("forward_dynamics#2", fd, "aba", aba, n, batches);
  pair("nonlinear_effects", ne, "nonLinearEffects", nle, n, batches);
  (void)Z;
  return 0;
}
"""


def robots_dir() -> Path:
    dist = importlib.metadata.distribution("example-robot-data")
    return Path(str(dist.locate_file("cmeel.prefix/share/example-robot-data/robots")))


def cmeel_prefix() -> Path:
    dist = importlib.metadata.distribution("pin")
    return Path(str(dist.locate_file("cmeel.prefix")))


def description(robot: str):
    from ctcgen.description import load_description

    rel, mimic, arm_only = ROBOTS[robot]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        desc = load_description(robots_dir() / rel, mimic=mimic)
    if arm_only:  # the Panda's fingers made fixed: the 7-DOF arm
        joints, index = [], 0
        for j in desc.joints:
            if "finger" in j.name:
                joints.append(dataclasses.replace(j, type="fixed", index=-1))
            elif j.type != "fixed":
                joints.append(dataclasses.replace(j, index=index))
                index += 1
            else:
                joints.append(j)
        controller = dataclasses.replace(desc.controller,
                                         settling_time=desc.controller.settling_time[:index])
        desc = dataclasses.replace(desc, name="panda7", joints=tuple(joints),
                                   controller=controller)
    return desc


def generation(robot: str, out: Path) -> dict[str, float]:
    """Stage times of a fresh build in a child process, and its peak memory (MB)."""
    code = (
        f"import json, sys, time; sys.path.insert(0, {str(ROOT)!r}); "
        f"sys.path.insert(0, {str(ROOT / 'bench')!r})\n"
        "from perf import description\n"
        "from ctcgen.pipeline import Progress, build_description\n"
        f"t0 = time.perf_counter(); d = description({robot!r}); t1 = time.perf_counter()\n"
        f"p = Progress(quiet=True); build_description(d, {str(out)!r}, force=True, progress=p)\n"
        "import resource as r\n"
        "peak = max(r.getrusage(r.RUSAGE_SELF).ru_maxrss,"
        " r.getrusage(r.RUSAGE_CHILDREN).ru_maxrss) / 1024\n"
        "print(json.dumps({'describe': t1 - t0, **p.times, 'peak MB': peak}))\n")
    start = time.perf_counter()
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          check=True)
    total = time.perf_counter() - start
    times = json.loads(proc.stdout.strip().splitlines()[-1])
    times["total (process)"] = total  # includes Python start-up and imports
    return times


def pin_states(model, desc, n: int, seed: int = 0):
    import pinocchio as pin

    rng = np.random.default_rng(seed)
    lo = np.array([j.lower if np.isfinite(j.lower) else -np.pi for j in desc.actuated])
    hi = np.array([j.upper if np.isfinite(j.upper) else np.pi for j in desc.actuated])
    nq = desc.nq
    q, qd = rng.uniform(lo, hi, (n, nq)), rng.uniform(-2, 2, (n, nq))
    qdd, u = rng.uniform(-5, 5, (n, nq)), rng.uniform(-5, 5, (n, nq))
    names = list(model.names)
    joints = [model.joints[names.index(name)] for name in desc.joint_names]
    Q = np.tile(pin.neutral(model), (n, 1))
    V, A, T = (np.zeros((n, model.nv)) for _ in range(3))
    for i, jm in enumerate(joints):
        if jm.nq == 2:
            Q[:, jm.idx_q], Q[:, jm.idx_q + 1] = np.cos(q[:, i]), np.sin(q[:, i])
        else:
            Q[:, jm.idx_q] = q[:, i]
        V[:, jm.idx_v], A[:, jm.idx_v], T[:, jm.idx_v] = qd[:, i], qdd[:, i], u[:, i]
    return [q, qd, qdd, u, Q, V, A, T]


def pinocchio_model(robot: str, desc):
    import pinocchio as pin

    rel = ROBOTS[robot][0]
    model = pin.buildModelFromUrdf(str(robots_dir() / rel))
    if ROBOTS[robot][2]:  # lock the fingers at 0, as in our 7-DOF description
        fingers = [model.getJointId(n) for n in model.names if "finger" in n]
        model = pin.buildReducedModel(model, fingers, pin.neutral(model))
    return model


CLONES = {  # --clones: which of the extension C's x86-64 clones the C driver may pick
    "all": [], "avx": ["NO_AVX512"], "none": ["NO_TARGET_CLONES"]}


def kernel_speed(robot: str, desc, out: Path, n: int, batches: int,
                 work: Path, clones: str = "all") -> dict[str, np.ndarray]:
    from ctcgen.bindings.build import extension_source

    model = pinocchio_model(robot, desc)
    model_file = work / f"{robot}.bin"
    model.saveToBinary(str(model_file))
    states = work / f"{robot}.states"
    with open(states, "wb") as fh:
        fh.writelines(np.ascontiguousarray(a, dtype=np.float64).tobytes()
                      for a in pin_states(model, desc, n))
    name = desc.name
    src = work / f"driver_{robot}.cpp"
    src.write_text(DRIVER.replace("@NAME@", name).replace("@NAME_UPPER@", name.upper()))
    prefix = cmeel_prefix()
    obj = work / f"{name}.o"
    defines = [f"-D{name.upper()}_{d}" for d in CLONES[clones]]
    ext = work / f"{name}_ext.c"  # what the Python extension compiles in place of NAME.c
    ext.write_text(extension_source(json.loads((out / "manifest.json").read_text())))
    subprocess.run(["gcc", "-O2", "-std=c99", *defines, "-c", str(ext), "-I", str(out), "-o",
                    str(obj)], check=True)
    exe = work / f"driver_{robot}"
    subprocess.run(["g++", "-O2", "-std=c++17", "-Wno-deprecated-declarations",
                    "-DPINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION",
                    "-DBOOST_MPL_LIMIT_LIST_SIZE=30", "-DBOOST_MPL_LIMIT_VECTOR_SIZE=30",
                    "-DBOOST_MPL_CFG_NO_PREPROCESSED_HEADERS", f"-I{prefix / 'include'}",
                    f"-I{prefix / 'include' / 'eigen3'}", f"-I{out}", str(src), str(obj),
                    "-o", str(exe), f"-L{prefix / 'lib'}", "-lpinocchio_default",
                    "-lboost_serialization", f"-Wl,-rpath,{prefix / 'lib'}"], check=True)
    proc = subprocess.run([str(exe), str(model_file), str(states), str(n), str(batches)],
                          capture_output=True, text=True, check=True)
    batches_ns = {}
    for line in proc.stdout.splitlines():
        key, *values = line.split()
        batches_ns[key] = np.array([float(v) for v in values])
    return batches_ns


def python_overhead(out: Path, batch: int = 100_000) -> dict[str, float]:
    """One computed_torque call through the Python kernel (the numpy method, and a
    call bound to fixed arrays with ``Kernel.bind``), and a batch of ``batch`` states
    through it, against the C loop over the same states (same process)."""
    import timeit

    import ctcgen

    k = ctcgen.load(out)
    g = k.default_gains()
    rng = np.random.default_rng(0)
    x = [rng.uniform(-1, 1, k.nq) for _ in range(5)]
    reps = 20000
    single = min(timeit.repeat(lambda: k.computed_torque(g, *x), number=reps, repeat=5)) / reps
    bound = k.bind("computed_torque", g, *x)
    bound_call = min(timeit.repeat(bound, number=reps, repeat=5)) / reps
    X = [np.ascontiguousarray(rng.uniform(-1, 1, (batch, k.nq))) for _ in range(5)]
    U = np.empty((batch, k.nq))
    ffi, lib = k._ffi, k._lib
    gs = k._gains_struct(g)
    ptrs = [ffi.from_buffer("double[]", a) for a in X]
    out_ptr = ffi.from_buffer("double[]", U, require_writable=True)
    fn = getattr(lib, f"{k.name}_batch_computed_torque")
    c_loop = min(timeit.repeat(lambda: fn(batch, gs, *ptrs, out_ptr), number=1, repeat=7))
    py_batch = min(timeit.repeat(lambda: k.computed_torque(g, *X), number=1, repeat=7))
    bufs = [ffi.from_buffer("double[]", a) for a in x]
    u = np.empty(k.nq)
    ub = ffi.from_buffer("double[]", u, require_writable=True)
    raw_fn = getattr(lib, f"{k.name}_computed_torque")
    raw = min(timeit.repeat(lambda: raw_fn(gs, *bufs, ub), number=reps, repeat=5)) / reps
    return {"Kernel.computed_torque single call [us]": single * 1e6,
            "Kernel.bind('computed_torque', ...) call [us]": bound_call * 1e6,
            "raw cffi lib call [us]": raw * 1e6,
            "batch via Kernel [ms]": py_batch * 1e3,
            "C loop [ms]": c_loop * 1e3, "batch / C loop": py_batch / c_loop}


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--robots", nargs="+", default=list(ROBOTS), choices=list(ROBOTS))
    p.add_argument("--states", type=int, default=1000, help="pool of random states")
    p.add_argument("--batches", type=int, default=31, help="timed passes over the pool")
    p.add_argument("--clones", choices=list(CLONES), default="all",
                   help="x86-64 clones of our expression code the driver may pick: all "
                        "(default), avx (no AVX-512), none (baseline x86-64 only)")
    p.add_argument("--json", help="also write the results here")
    p.add_argument("--markdown", help="also write the tables of docs/performance.md here")
    p.add_argument("--compare", nargs="+", metavar="JSON",
                   help="print only a table of the ratios in these --json results side by "
                        "side (e.g. one run per --clones) and exit")
    args = p.parse_args()
    if args.compare:
        print(compare([json.loads(Path(f).read_text()) for f in args.compare]))
        return 0
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        for robot in args.robots:
            desc = description(robot)
            out = work / desc.name
            gen = generation(robot, out)
            manifest = json.loads((out / "manifest.json").read_text())
            ops = {f["name"]: f["operations_by_formulation"] for f in manifest["functions"]
                   if f["operations"] is not None}
            speed = speed_rows(kernel_speed(robot, desc, out, args.states, args.batches, work,
                                            args.clones))
            results[robot] = {"nq": desc.nq, "generation": gen, "operations": ops,
                              "speed": speed, "clones": args.clones}
            if desc.nq == 7:
                results[robot]["python"] = python_overhead(out)
            print_robot(robot, results[robot])
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=2))
    if args.markdown:
        Path(args.markdown).write_text(markdown(results))
    return 0


def markdown(results: dict) -> str:
    """The measured tables, as they appear in docs/performance.md."""
    clones = {r["clones"] for r in results.values()}
    out = [f"### Kernel speed (`--clones {', '.join(sorted(clones))}`)", "",
           "ns per call: median (min-max) over interleaved batches; ratio: median of the "
           "per-batch ratios ours / Pinocchio.", "",
           "| robot | ours | ns | Pinocchio | ns | ratio | target |",
           "|---|---|---:|---|---:|---:|---|"]
    for robot, r in results.items():
        for row in r["speed"]:
            a, b, target = row["ours_ns"], row["peer_ns"], row["target"]
            verdict = "" if target is None else (
                f"<= {target} met" if row["ratio"] <= target else f"<= {target} **missed**")
            out.append(f"| {robot} ({r['nq']}) | {row['ours']} | {a[0]:.0f} ({a[1]:.0f}-"
                       f"{a[2]:.0f}) | {row['peer']} | {b[0]:.0f} ({b[1]:.0f}-{b[2]:.0f}) | "
                       f"{row['ratio']:.3f} | {verdict} |")
    out += ["", "Pinocchio's `crba` and `aba` were timed in both conventions (median ns); "
                "the faster is the peer above:", "",
            "| robot | crba LOCAL | crba WORLD | aba LOCAL | aba WORLD |",
            "|---|---:|---:|---:|---:|"]
    for robot, r in results.items():
        alt = {row["ours"]: row["alternatives"] for row in r["speed"]}
        m, f = alt["mass_matrix"], alt["forward_dynamics"]
        out.append(f"| {robot} | {m['crba']:.0f} | {m['crba_world']:.0f} | {f['aba']:.0f} | "
                   f"{f['aba_world']:.0f} |")
    out += ["", "### Generation: seconds per stage (`ctcgen build`, fresh, in a child process)",
            "", "| robot | describe | recursive | generate | compile | total (process) | "
                "peak memory |", "|---|---:|---:|---:|---:|---:|---:|"]
    for robot, r in results.items():
        g = r["generation"]
        out.append(f"| {robot} | {g['describe']:.2f} | {g['recursive']:.2f} | "
                   f"{g['generate']:.2f} | {g['compile']:.2f} | {g['total (process)']:.2f} | "
                   f"{g['peak MB']:.0f} MB |")
    out += ["", "### Operation counts (CasADi SX instructions after CSE), per formulation built",
            "", "| robot | function | operations |", "|---|---|---|"]
    for robot, r in results.items():
        for fn, counts in r["operations"].items():
            shown = ", ".join(f"{k}: {v}" for k, v in counts.items())
            out.append(f"| {robot} | {fn} | {shown} |")
    for robot, r in results.items():
        if "python" in r:
            out += ["", f"### Python ({robot}, computed_torque)", "",
                    "| measure | value |", "|---|---:|"]
            out += [f"| {k} | {v:.3f} |" for k, v in r["python"].items()]
    return "\n".join(out) + "\n"


def compare(runs: list[dict]) -> str:
    """Markdown: per robot and function, the ratio ours / Pinocchio of each run."""
    names = [f"`--clones {next(iter(r.values()))['clones']}`" for r in runs]
    out = ["| robot | function | " + " | ".join(names) + " | target |",
           "|---|---|" + "---:|" * len(runs) + "---|"]
    for robot, first in runs[0].items():
        for k, row in enumerate(first["speed"]):
            if row["target"] is None:
                continue
            ratios = [f"{r[robot]['speed'][k]['ratio']:.3f}" for r in runs]
            out.append(f"| {robot} | {row['ours']} | " + " | ".join(ratios)
                       + f" | <= {row['target']} |")
    return "\n".join(out)


def print_robot(robot: str, r: dict) -> None:
    print(f"\n## {robot} ({r['nq']} joints)")
    gen = r["generation"]
    print("generation: " + ", ".join(f"{k} {v:.2f} s" if k != "peak MB" else f"peak {v:.0f} MB"
                                      for k, v in gen.items()))
    print(f"{'ours':<18} {'ns (med/min/max)':>22}  {'Pinocchio':<26} {'ns (med/min/max)':>22}"
          f"  {'ratio':>6}  target")
    for row in r["speed"]:
        a, b, target = row["ours_ns"], row["peer_ns"], row["target"]
        flag = "" if target is None else ("ok" if row["ratio"] <= target else "MISSED")
        tgt = "" if target is None else f"<= {target}"
        print(f"{row['ours']:<18} {a[0]:>8.1f} {a[1]:>6.1f} {a[2]:>6.1f}  {row['peer']:<26} "
              f"{b[0]:>8.1f} {b[1]:>6.1f} {b[2]:>6.1f}  {row['ratio']:>6.3f}  {tgt} {flag}")
    print("operations (per formulation built): " + "; ".join(
        f"{k} {'/'.join(f'{f}={n}' for f, n in v.items())}" for k, v in r["operations"].items()))
    if "python" in r:
        print("python: " + ", ".join(f"{k} {v:.3f}" for k, v in r["python"].items()))


if __name__ == "__main__":
    os.environ.setdefault("PYTHONHASHSEED", "0")
    raise SystemExit(main())
