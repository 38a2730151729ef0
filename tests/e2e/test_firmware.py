"""Firmware readiness: the generated C on an emulated Cortex-M4, cross-compiled sizes,
the firmware example, sanitizers, valgrind, and no mutable global state.

The MCU check: ``tests/fixtures/firmware/check_kernels.c`` evaluates computed_torque,
robust_torque, inverse_dynamics, mass_matrix, coriolis_matrix, gravity_vector,
forward_dynamics and a short closed loop at reference states produced here, on QEMU's
``mps2-an386``
(Cortex-M4F, newlib semihosting), and its printout is compared with the host's double
kernel at the same inputs. Bounds (normwise relative error, see ctcgen.verify):

- float build: 1e-4. Single precision has a unit roundoff of 6e-8; the kernels chain
  hundreds of operations with cancellation (M's condition number for the hand is ~1e4),
  and the host's own float build measures ~1e-6 against double, so 1e-4 leaves room
  for a different libm (newlib's sinf/cosf) without hiding a wrong result (those are O(1)).
- double build: 1e-12. The Cortex-M4F computes doubles in software, IEEE-correctly; only
  newlib's sin/cos may differ from glibc's in the last bit.

Outside CI these tests are skipped, with the reason, when the tools are missing.
"""
from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from ctcgen.bindings.build import extension_source
from ctcgen.commands.verify import relative_error
from ctcgen.control.gains import Robust

from helpers import ROOT, at_root, missing, require_tool

HERE = ROOT / "tests" / "fixtures" / "firmware"
M4F = ["-mcpu=cortex-m4", "-mthumb", "-mfpu=fpv4-sp-d16", "-mfloat-abi=hard", "-O2"]
N_STATES, SIM_STEPS = 12, 50
TOLERANCE = {"float": 1e-4, "double": 1e-12}
FUNCTIONS = ("computed_torque", "robust_torque", "inverse_dynamics", "mass_matrix",
             "coriolis_matrix", "gravity_vector", "forward_dynamics")
#: The robust law's constants in check_kernels.c (nonzero: the examples have none).
ROBUST = Robust(0.25, 2.0, 0.5, 0.125, 0.3)


need = require_tool


def need_newlib(*libraries: str) -> None:
    """Skip unless arm-none-eabi-gcc finds newlib's ``libraries`` for the Cortex-M4F (the
    compiler is often installed without it; it then echoes the bare name back)."""
    need("arm-none-eabi-gcc")
    for lib in libraries:
        proc = subprocess.run(["arm-none-eabi-gcc", *M4F, f"-print-file-name={lib}"],
                              capture_output=True, text=True)
        found = proc.stdout.strip()
        if proc.returncode != 0 or found == lib or not Path(found).is_file():
            missing(f"newlib for arm-none-eabi ({lib} not found by arm-none-eabi-gcc "
                    "-print-file-name)", "apt: .ci/run installs the Debian package "
                    "libnewlib-arm-none-eabi (as root)")


@pytest.fixture(scope="module")
def sources(built):
    """``sources(name, precision, tmp)``: a copy in ``tmp`` of the example's generated
    sources (NAME.c, NAME_sim.c, the header, the firmware example, the manifest,
    resources.json), taken from the session's build of it (conftest's ``built``, which
    other tests load: the sources do not depend on the extension's compile) instead of
    generated again by each test (13 tests here used to derive the hand's kernels again,
    each). Each test gets its own copy, since they write next to the sources (states.h,
    objects, make's products)."""

    def copy(name: str, precision: str, tmp: Path) -> Path:
        out = tmp / f"{name}-{precision}"
        shutil.copytree(built(name, precision).out_dir, out,
                        ignore=shutil.ignore_patterns("_*_cffi_*", "__pycache__"))
        return out

    return copy


def write_states(out: Path, nq: int, precision: str, seed: int = 0) -> dict[str, np.ndarray]:
    """states.h with random inputs (float32-exact in float builds); returns them."""
    rng = np.random.default_rng(seed)
    names = ("Q", "QD", "QDD", "Q_REF", "QD_REF", "QDD_REF")
    arrays = {k: rng.uniform(-1.5, 1.5, (N_STATES, nq)) for k in names}
    if precision == "float":
        arrays = {k: v.astype(np.float32).astype(float) for k, v in arrays.items()}
    suffix = "f" if precision == "float" else ""
    lines = [f"#define N_STATES {N_STATES}", f"#define SIM_STEPS {SIM_STEPS}"]
    for k, v in arrays.items():
        rows = ", ".join("{" + ", ".join(f"{x:.17g}{suffix}" for x in row) + "}" for row in v)
        lines.append(f"static const REAL {k}[{N_STATES}][{nq}] = {{{rows}}};")
    (out / "states.h").write_text("\n".join(lines) + "\n")
    return arrays


def expected(kernel, s: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    g = kernel.default_gains()
    want = {
        "computed_torque": kernel.computed_torque(g, s["Q"], s["QD"], s["Q_REF"], s["QD_REF"],
                                                  s["QDD_REF"]),
        "robust_torque": kernel.robust_torque(g, ROBUST, s["Q"], s["QD"], s["Q_REF"],
                                              s["QD_REF"], s["QDD_REF"]),
        "inverse_dynamics": kernel.inverse_dynamics(s["Q"], s["QD"], s["QDD"]),
        "mass_matrix": kernel.mass_matrix(s["Q"]),
        "coriolis_matrix": kernel.coriolis_matrix(s["Q"], s["QD"]),
        "gravity_vector": kernel.gravity_vector(s["Q"]),
        "forward_dynamics": kernel.forward_dynamics(s["Q"], s["QD"], s["QDD"]),
    }
    r = np.tile(s["Q_REF"][0], (SIM_STEPS + 1, 1))
    z = np.zeros_like(r)
    _, q, _, _ = kernel.simulate(g, s["Q"][0], s["QD"][0], r, z, z, z, dt=0.001)
    want["simulate"] = q[-1][None]
    return want


def parse(text: str) -> tuple[dict[str, np.ndarray], int]:
    rows: dict[str, list[list[float]]] = {}
    status = None
    for line in text.splitlines():
        parts = line.split()
        if parts and parts[0] == "status":
            status = int(parts[1])
        elif len(parts) > 2 and re.fullmatch(r"[a-z_]+", parts[0]):
            rows.setdefault(parts[0], []).append([float(x) for x in parts[2:]])
    assert status is not None, f"no status line in:\n{text[-2000:]}"
    return {k: np.array(v) for k, v in rows.items()}, status


def check(got: dict[str, np.ndarray], want: dict[str, np.ndarray], tol: float) -> dict:
    errors = {}
    for name, w in want.items():
        g = got[name]
        errors[name] = relative_error(g.reshape(len(g), -1), w.reshape(len(w), -1))
    assert max(errors.values()) <= tol, errors
    return errors


def compile_harness(cc: str, flags: list[str], out: Path, name: str, precision: str,
                    exe: Path, extra: list[str] = (), extension: bool = False) -> None:
    """check_kernels.c with NAME.c and NAME_sim.c as firmware compiles them, or (with
    ``extension``) with the Python extension's NAME_ext.c in place of NAME.c."""
    kernel = out / f"{name}.c"
    if extension:
        kernel = out / f"{name}_ext.c"
        kernel.write_text(extension_source(json.loads((out / "manifest.json").read_text())))
    cmd = [cc, *flags, "-std=c99", f"-DROBOT={name}", f"-DROBOT_UPPER={name.upper()}",
           f"-DREAL={precision}", "-include", str(out / f"{name}.h"), "-I", str(out),
           str(HERE / "check_kernels.c"), str(kernel), str(out / f"{name}_sim.c"), *extra,
           "-lm", "-o", str(exe)]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr


@pytest.fixture(scope="module")
def host_kernels(built):
    return {name: built(name) for name in ("pendulum", "hand")}


@pytest.mark.parametrize("precision", ["float", "double"])
@pytest.mark.parametrize("name", ["pendulum", "hand"])
def test_runs_on_emulated_cortex_m4(name: str, precision: str, tmp_path: Path,
                                    host_kernels, sources) -> None:
    need("arm-none-eabi-gcc", "qemu-system-arm")
    need_newlib("libc.a", "librdimon.a")
    out = sources(name, precision, tmp_path)
    s = write_states(out, host_kernels[name].nq, precision)
    elf = tmp_path / "check.elf"
    compile_harness("arm-none-eabi-gcc", [*M4F, "--specs=rdimon.specs", "-T",
                                          str(HERE / "mps2.ld")],
                    out, name, precision, elf, [str(HERE / "startup.c")])
    proc = subprocess.run(["qemu-system-arm", "-machine", "mps2-an386", "-cpu", "cortex-m4",
                           "-nographic", "-monitor", "none", "-serial", "none",
                           "-semihosting-config", "enable=on,target=native", "-kernel", str(elf)],
                          capture_output=True, text=True, timeout=120)
    got, status = parse(proc.stdout)
    assert status == 0 and proc.returncode == 0, proc.stdout[-1000:] + proc.stderr
    check(got, expected(host_kernels[name], s), TOLERANCE[precision])


@pytest.mark.parametrize("precision", ["float", "double"])
@pytest.mark.parametrize("name", ["pendulum", "hand"])
def test_firmware_example_cross_compiles(name: str, precision: str, tmp_path: Path,
                                         sources) -> None:
    need("arm-none-eabi-gcc", "make")
    need_newlib("libc_nano.a", "libm.a")
    out = sources(name, precision, tmp_path)
    proc = subprocess.run(["make", "-C", str(out / "firmware"), "arm"], capture_output=True,
                          text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    lines = proc.stdout.splitlines()
    header = next(i for i, line in enumerate(lines) if line.split()[:3] == ["text", "data",
                                                                             "bss"])
    text, data, bss = (int(x) for x in lines[header + 1].split()[:3])
    assert 0 < text + data < 256 * 1024  # flash of a small Cortex-M4
    assert data + bss < 32 * 1024
    stack = [int(line.split("\t")[1]) for su in (out / "firmware").glob("*.su")
             for line in su.read_text().splitlines()]
    assert stack and max(stack) < 4096


@pytest.mark.parametrize("precision", ["double", "float"])
def test_firmware_example_runs_on_host(precision: str, tmp_path: Path, sources) -> None:
    need("make")
    out = sources("hand", precision, tmp_path)
    flags = "-std=c99 -O2 -Wall -Wextra -Wpedantic -Wshadow -Wconversion -Werror" + (
        " -Wdouble-promotion" if precision == "float" else "")
    proc = subprocess.run(["make", "-C", str(out / "firmware"), "host", f"CFLAGS={flags}"],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "largest |q - q_ref|" in proc.stdout
    # the law chosen at build time: the robust law (its constants zero without an
    # uncertainty, so it settles as the plain law does), the adaptive law (its estimates
    # start at the model's, in RAM, an Euler step per period), and an unknown law refused.
    # These at -O0 (every front-end warning; the kernel's -O2 warnings are the line above's
    # and tests/e2e/test_generated.py's): each build compiles the hand's NAME.c again.
    for law, ok in (("ROBUST", True), ("ADAPTIVE", True), ("ADAPTIVE_X", False)):
        subprocess.run(["make", "-C", str(out / "firmware"), "clean"], capture_output=True)
        proc = subprocess.run(["make", "-C", str(out / "firmware"), "host", f"LAW={law}",
                               f"CFLAGS={flags.replace('-O2', '-O0')}"], capture_output=True,
                              text=True)
        assert (proc.returncode == 0) == ok, proc.stdout + proc.stderr
        assert ("largest |q - q_ref|" in proc.stdout) == ok
    readme = (out / "firmware" / "README.md").read_text()
    assert "hand_computed_torque" in readme and "`../resources.json`" in readme
    resources = json.loads((out / "resources.json").read_text())
    assert (resources["stack_bytes"]["hand_computed_torque"] > 0 if resources["compiler"]
            else resources["reason"]), resources  # no figures only with a reason (not gcc)


@pytest.mark.parametrize("extension", [False, True], ids=["portable", "extension"])
@pytest.mark.parametrize("name", ["arm3", "hand"])
def test_sanitizers_report_nothing(name: str, extension: bool, tmp_path: Path,
                                   built, sources) -> None:
    """The portable files, and the extension's C (the clones, the vector cos and sin).
    At -O0: the sanitizers' checks are inserted whatever the level (ASan instruments every
    access there, none optimised away), for a third of the compile at -O1 (the hand: 3.6
    against 11.8 CPU s)."""
    need("gcc")
    out = sources(name, "double", tmp_path)
    k = built(name)
    s = write_states(out, k.nq, "double")
    exe = tmp_path / "check_asan"
    compile_harness("gcc", ["-O0", "-g", "-fsanitize=address,undefined",
                            "-fno-sanitize-recover=all", "-fno-omit-frame-pointer"],
                    out, name, "double", exe, extension=extension)
    proc = subprocess.run([str(exe)], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0 and proc.stderr == "", proc.stderr[-2000:]
    got, status = parse(proc.stdout)
    assert status == 0
    check(got, expected(k, s), 1e-13)


@pytest.mark.parametrize("name", ["arm3", "hand"])
def test_valgrind_reports_nothing(name: str, tmp_path: Path, built, sources) -> None:
    """Memcheck on the portable files, built at -O0 -g (what valgrind's manual advises:
    every read as written; a fifth of -O2's compile)."""
    need("gcc", "valgrind")
    out = sources(name, "double", tmp_path)
    write_states(out, built(name).nq, "double")
    exe = tmp_path / "check"
    compile_harness("gcc", ["-O0", "-g"], out, name, "double", exe)
    proc = subprocess.run(["valgrind", "--error-exitcode=3", "--leak-check=full", str(exe)],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "ERROR SUMMARY: 0 errors" in proc.stderr


@pytest.mark.parametrize("precision", ["double", "float"])
def test_no_mutable_global_state(precision: str, tmp_path: Path, sources) -> None:
    """The kernel and simulator objects define no writable data (no .data/.bss symbols):
    reentrant. At -O0, which keeps every object the C defines (-O2 may drop an unused
    one), for a fifth of the compile."""
    need("gcc", "nm")
    out = sources("hand", precision, tmp_path)
    for unit in ("hand.c", "hand_sim.c"):
        obj = tmp_path / "hand.o"
        subprocess.run(["gcc", "-std=c99", "-O0", "-I", str(out), "-c", str(out / unit), "-o",
                        str(obj)], check=True)
        symbols = subprocess.run(["nm", str(obj)], capture_output=True, text=True,
                                 check=True).stdout.split("\n")
        writable = [s for s in symbols if len(s.split()) == 3 and s.split()[1] in "BbDdGgSs"]
        assert writable == [], (unit, writable)


@pytest.mark.parametrize("precision", ["double", "float"])
def test_portable_files_compile_strictly_for_cortex_m4(precision: str, tmp_path: Path,
                                                       sources) -> None:
    """NAME.c and NAME_sim.c as a firmware build compiles them: arm-none-eabi-gcc, ISO C99,
    every warning an error (the host compilers' checks are in test_generated.py)."""
    need("arm-none-eabi-gcc")
    for name in ("pendulum", "hand"):
        out = sources(name, precision, tmp_path)
        for unit in (f"{name}.c", f"{name}_sim.c"):
            proc = subprocess.run(["arm-none-eabi-gcc", *M4F, "-std=c99", "-pedantic", "-Wall",
                                   "-Wextra", "-Wshadow", "-Wconversion", "-Werror",
                                   *(["-Wdouble-promotion"] if precision == "float" else []),
                                   "-I", str(out), "-c", str(out / unit), "-o",
                                   str(tmp_path / "unit.o")], capture_output=True, text=True)
            assert proc.returncode == 0, f"{unit}: {proc.stderr}"


@pytest.mark.parametrize("precision", ["double", "float"])
def test_runtime_params_build_compiles_strictly_for_cortex_m4(precision: str,
                                                              tmp_path: Path) -> None:
    """A --params runtime build (every function takes NAME_params_t *p) compiles for the
    Cortex-M4F as strictly as the literal one (compile only); its firmware example runs
    on the host."""
    import ctcgen

    need("arm-none-eabi-gcc")
    out = tmp_path / "arm3"
    with at_root():
        ctcgen.build("examples/arm3.yaml", out, precision=precision, params="runtime",
                     compile=False, force=True, resources=False)  # not read here
    for unit in ("arm3.c", "arm3_sim.c"):
        obj = tmp_path / f"{unit}.o"
        proc = subprocess.run(["arm-none-eabi-gcc", *M4F, "-std=c99", "-pedantic", "-Wall",
                               "-Wextra", "-Wshadow", "-Wconversion", "-Werror",
                               *(["-Wdouble-promotion"] if precision == "float" else []),
                               "-I", str(out), "-c", str(out / unit), "-o", str(obj)],
                              capture_output=True, text=True)
        assert proc.returncode == 0, f"{unit}: {proc.stderr}"
    assert "arm3_params_t" in (out / "arm3.h").read_text()
    if shutil.which("make") and shutil.which("gcc"):  # the example's loop, on the host
        # at -O0: the host compilers' -O2 warnings on a runtime build are
        # tests/codegen/test_runtime_params.py's (test_runtime_c_compiles_strictly)
        flags = "-std=c99 -O0 -Wall -Wextra -Wpedantic -Wshadow -Wconversion -Werror" + (
            " -Wdouble-promotion" if precision == "float" else "")
        proc = subprocess.run(["make", "-C", str(out / "firmware"), "host", f"CFLAGS={flags}"],
                              capture_output=True, text=True)
        assert proc.returncode == 0, proc.stdout + proc.stderr
        assert "largest |q - q_ref|" in proc.stdout


def test_missing_newlib_skips_with_the_reason(tmp_path: Path,
                                              monkeypatch: pytest.MonkeyPatch) -> None:
    """A cross compiler without newlib echoes the library name back: skip, saying so
    (outside CI; under CI=true it fails, tests/project/test_suite.py checks that)."""
    monkeypatch.delenv("CI", raising=False)
    fake = tmp_path / "arm-none-eabi-gcc"
    fake.write_text("#!/bin/sh\nfor a; do case $a in -print-file-name=*) "
                    "echo \"${a#-print-file-name=}\";; esac; done\n")
    fake.chmod(0o755)
    monkeypatch.setenv("PATH", f"{tmp_path}{os.pathsep}{os.environ['PATH']}")
    with pytest.raises(pytest.skip.Exception, match=re.escape("newlib for arm-none-eabi "
                                                              "(libc.a not found")):
        need_newlib("libc.a")


def test_gitignore_covers_what_the_makefile_builds(tmp_path: Path, sources) -> None:
    """firmware/.gitignore ignores exactly the Makefile's products: those `make clean`
    removes, and every file `make host` leaves behind (checked with git itself)."""
    need("make", "cc", "git")
    out = sources("pendulum", "double", tmp_path)
    fw = out / "firmware"
    patterns = [ln for ln in (fw / ".gitignore").read_text().splitlines()
                if ln and not ln.startswith("#")]
    makefile = (fw / "Makefile").read_text()
    clean = re.search(r"^clean:\n\trm -f (.*)$", makefile, re.MULTILINE).group(1).split()
    assert sorted(p.lstrip("/") for p in patterns) == \
        sorted(c.replace("$(NAME)", "pendulum") for c in clean)
    before = {p.name for p in fw.iterdir()}
    proc = subprocess.run(["make", "-C", str(fw), "host"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    built = sorted({p.name for p in fw.iterdir()} - before)
    assert "pendulum_host" in built
    subprocess.run(["git", "init", "-q", str(fw)], check=True)
    ignored = subprocess.run(["git", "-C", str(fw), "check-ignore", *built],
                             capture_output=True, text=True).stdout.split()
    assert sorted(ignored) == built
    sources_ignored = subprocess.run(["git", "-C", str(fw), "check-ignore", *sorted(before)],
                                     capture_output=True, text=True).stdout.split()
    assert sources_ignored == []
