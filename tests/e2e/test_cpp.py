"""NAME.hpp, the C++17 interface: every wrapper returns what the C function returns and
writes the same bytes, on std::array and (Eigen included first) on fixed-size Eigen
types; Controller::update equals the law's C function, clamped to the effort limits;
the joint metadata is constexpr. Compiled with g++ and clang++, with and without Eigen,
`-std=c++17 -Wall -Wextra -Werror -pedantic` (Eigen as a system header); the g++ builds
under AddressSanitizer and UBSan (Debian's clang ships without the sanitizers' runtime),
the clang++ builds at -O2; the kernel's C compiled as C99 beside it by the matching C
compiler.

The program is written here from the build's manifest, so it calls every function the
build has (the closed-loop simulations, which take callbacks and sample arrays, are left
to the C API).
Debian's g++, clang and libeigen3-dev (installed by .ci/run); skipped locally without them.
"""
from __future__ import annotations

import json
import subprocess
from pathlib import Path

import pytest

from helpers import missing, require_tool

EIGEN = Path("/usr/include/eigen3")
SIZES = {"nq": "nq", "np": "np", "nb": "nb"}
STRUCTS = {"gains": "default_gains", "robust": "robust_default", "adaptive": "default_adaptive",
           "params": "params_default"}


def _wrapped(manifest: dict) -> list[dict]:
    return [f for f in manifest["functions"]
            if not any(a["shape"] in ("samples", "options") for a in f["args"])]


def _count(dims: list[str]) -> str:
    return " * ".join(dims)


def program(manifest: dict, eigen: bool) -> str:
    """A C++ program that checks every wrapper of ``manifest``'s NAME.hpp against the C
    function (return code and output bytes), and Controller against the laws."""
    name, real = manifest["name"], manifest["real"]
    lines = [f"// checks {name}.hpp against {name}.h (tests/e2e/test_cpp.py)"]
    if eigen:
        lines.append("#include <Eigen/Core>")
    lines += ["#include <cstdio>", "#include <cstring>", f'#include "{name}.hpp"',
              f"namespace k = ctcgen::{name};", "static int failures = 0;",
              "#define CHECK(c) do { if (!(c)) { std::printf(\"FAIL %s:%d %s\\n\", __FILE__, "
              "__LINE__, #c); ++failures; } } while (0)",
              "template <class T> static bool same(const T &a, const T &b) "
              "{ return std::memcmp(&a, &b, sizeof a) == 0; }",
              f"template <class T> static void fill(T *x, std::size_t n, {real} seed) "
              "{ for (std::size_t i = 0; i < n; ++i) x[i] = "
              f"static_cast<{real}>(0.3 * seed + 0.17 * static_cast<double>(i % 7) - 0.4); }}",
              "static_assert(k::joint_index(k::joint_names[0]) == 0, \"constexpr names\");",
              "static_assert(k::joint_index(\"no such joint\") == -1, \"unknown name\");",
              "int main() {"]
    for shape, fn in STRUCTS.items():
        if any(a["shape"] == shape for f in manifest["functions"] for a in f["args"]) and \
                (shape != "params" or manifest.get("runtime_params")):
            lines += [f"  {name}_{shape}_t {shape}_v;",
                      f"  CHECK({name}_{fn}(&{shape}_v) == {name.upper()}_OK);"]
    for i, f in enumerate(_wrapped(manifest)):
        call_c, call_cpp, checks = [], [], []
        for a in f["args"]:
            var = f"{a['name']}_{i}"
            if a["shape"] in STRUCTS:
                if a["direction"] == "in":
                    call_c.append(f"&{a['shape']}_v")
                    call_cpp.append(f"{a['shape']}_v")
                else:
                    lines += [f"  {name}_{a['shape']}_t {var}_c{{}}, {var}_cpp{{}};"]
                    call_c.append(f"&{var}_c")
                    call_cpp.append(f"{var}_cpp")
                    checks.append(f"same({var}_c, {var}_cpp)")
                continue
            n = _count([f"k::{SIZES[d]}" for d in a["dims"]])
            rows, cols = (a["dims"] + ["1"])[:2] if a["shape"] == "matrix" else (a["dims"][0], 1)
            if eigen:
                typ = (f"k::Vec<k::{rows}>" if a["shape"] == "vector"
                       else f"k::Mat<k::{rows}, k::{cols}>")
            else:
                typ = f"std::array<{real}, {n}>"
            if a["direction"] == "in":
                lines += [f"  {typ} {var};", f"  fill({var}.data(), {n}, {i + 1});"]
                call_c.append(f"{var}.data()")
                call_cpp.append(var)
            else:
                lines += [f"  {typ} {var}_c, {var}_cpp;",
                          f"  fill({var}_c.data(), {n}, -1); fill({var}_cpp.data(), {n}, -1);"]
                call_c.append(f"{var}_c.data()")
                call_cpp.append(f"{var}_cpp")
                checks.append(f"std::memcmp({var}_c.data(), {var}_cpp.data(), "
                              f"sizeof({real}) * static_cast<std::size_t>({n})) == 0")
        lines += [f"  {{ int rc_c = {f['c_name']}({', '.join(call_c)});",
                  f"    k::Status rc = k::{f['name']}({', '.join(call_cpp)});",
                  "    CHECK(static_cast<int>(rc) == rc_c);"]
        lines += [f"    CHECK({c});" for c in checks] + ["  }"]
    # the controller, each law against its C function, clamped
    ctor = "controller(params_v)" if manifest.get("runtime_params") else "controller"
    lines += [f"  k::Controller {ctor};", "  CHECK(controller.status() == k::Status::ok);",
              f"  std::array<{real}, k::nq> q, qd, q_ref, qd_ref, qdd_ref, u, u_c;",
              "  fill(q.data(), k::nq, 1); fill(qd.data(), k::nq, 2); "
              "fill(q_ref.data(), k::nq, 3);",
              "  fill(qd_ref.data(), k::nq, 4); fill(qdd_ref.data(), k::nq, 5);"]
    p = "&params_v, " if manifest.get("runtime_params") else ""
    args = {"q": "q.data()", "qd": "qd.data()", "q_ref": "q_ref.data()",
            "qd_ref": "qd_ref.data()", "qdd_ref": "qdd_ref.data()", "u": "u_c.data()",
            "g": "&controller.gains()", "r": "&controller.robust()", "p": "&params_v"}
    functions = {f["c_name"]: f for f in manifest["functions"]}
    for law in manifest["laws"]:
        f = functions[law["function"]]
        if law["name"] in ("adaptive", "composite"):  # their state: not Controller's
            continue
        c_args = ", ".join(args[a["name"]] for a in f["args"])
        lines += [f"  controller.set_law(k::Controller::Law::{law['name']});",
                  "  CHECK(controller.update(q, qd, q_ref, qd_ref, qdd_ref, u) == k::Status::ok);",
                  f"  CHECK({law['function']}({c_args}) == {name.upper()}_OK);",
                  "  for (std::size_t i = 0; i < k::nq; ++i) {",
                  "    if (u_c[i] > k::effort_limit[i]) u_c[i] = k::effort_limit[i];",
                  "    if (u_c[i] < -k::effort_limit[i]) u_c[i] = -k::effort_limit[i];",
                  "  }", "  CHECK(same(u, u_c));"]
    del p
    lines += ["  std::printf(\"%d failures\\n\", failures);", "  return failures != 0;", "}"]
    return "\n".join(lines) + "\n"


@pytest.fixture(scope="module")
def kernel_object(built, tmp_path_factory: pytest.TempPathFactory):
    """arm3's build, and a folder for each compiler's object of NAME.c (made once)."""
    kernel = built("arm3")
    return kernel, tmp_path_factory.mktemp("cpp")


@pytest.mark.parametrize("cxx, cc", [("g++", "gcc"), ("clang++", "clang")])
@pytest.mark.parametrize("eigen", [False, True], ids=["std_array", "eigen"])
def test_the_cpp_header_equals_the_c(kernel_object, cxx: str, cc: str, eigen: bool) -> None:
    require_tool(cxx, cc)
    if eigen and not (EIGEN / "Eigen" / "Core").exists():
        missing("Eigen", "apt: .ci/run installs the Debian package libeigen3-dev (as root)")
    kernel, tmp = kernel_object
    src = Path(kernel.out_dir)
    manifest = json.loads((src / "manifest.json").read_text())
    name = manifest["name"]
    sanitize = (["-fsanitize=address,undefined", "-fno-sanitize-recover=all", "-g0", "-O0"]
                if cc == "gcc" else ["-O2"])
    obj = tmp / f"{name}-{cc}.o"
    if not obj.exists():
        subprocess.run([cc, "-std=c99", *sanitize, "-c", str(src / f"{name}.c"), "-o", str(obj)],
                       check=True)
    test = tmp / f"check-{cxx}-{eigen}.cpp"
    test.write_text(program(manifest, eigen))
    exe = tmp / f"check-{cxx}-{eigen}"
    flags = ["-std=c++17", "-Wall", "-Wextra", "-Werror", "-pedantic", *sanitize,
             "-I", str(src), *(["-isystem", str(EIGEN)] if eigen else [])]
    done = subprocess.run([cxx, *flags, str(test), str(obj), "-lm", "-o", str(exe)],
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr[-4000:]
    run = subprocess.run([str(exe)], capture_output=True, text=True)
    assert run.returncode == 0 and run.stdout.strip().endswith("0 failures"), \
        run.stdout[-4000:] + run.stderr[-4000:]
