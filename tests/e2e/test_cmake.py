"""A build consumed by a C project outside its folder, the three ways a build offers
(CMakeLists.txt, cmake/NAMEConfig.cmake.in, cmake/NAME.pc.in): ``add_subdirectory``, an
installed package found by ``find_package(NAME CONFIG)``, and pkg-config. The consumer
(tests/fixtures/cmake/consumer.c) maps the joints by name and calls the law; its output
equals the Python kernel's to the last bit (double): both evaluate cos and sin with
NAME.c's own NAME_sincos, not the host's libm or libmvec; the header's joint
metadata (NAME_JOINT_NAMES, NAME_GAINS_DEFAULT, NAME_joint_index) says what the
description says. The installed build also compiles its C++ control-loop example
(controller/main.cpp) with -Wall -Wextra -Werror -pedantic and runs it.

Debian's cmake and pkg-config (installed by .ci/run); skipped locally without them.
"""
from __future__ import annotations

import os
import platform
import re
import subprocess
from pathlib import Path

import numpy as np
import pytest

from helpers import ROOT, require_tool

CONSUMER = ROOT / "tests" / "fixtures" / "cmake"


def _run(cmd: list[str], **kw) -> str:
    done = subprocess.run(cmd, capture_output=True, text=True, **kw)
    assert done.returncode == 0, f"{' '.join(cmd)}:\n{done.stdout}\n{done.stderr}"
    return done.stdout


def _consumer(name: str, folder: Path) -> Path:
    folder.mkdir()
    text = (CONSUMER / "consumer.c").read_text()
    (folder / "consumer.c").write_text(text.replace("@name@", name).replace("@NAME@",
                                                                          name.upper()))
    (folder / "CMakeLists.txt").write_text((CONSUMER / "CMakeLists.txt").read_text())
    return folder


def _check(out: str, kernel, stdin: str, u: np.ndarray) -> None:
    lines = out.splitlines()
    names = list(kernel.joint_names)
    assert lines[:len(names)] == [f"joint {i} {n} {i}" for i, n in enumerate(names)]
    assert lines[len(names):len(names) + 2] == ["unknown -1", "gains_default_equal 1"]
    got = [float.fromhex(line.split()[1]) for line in lines[len(names) + 2:]]
    assert np.array_equal(got, u), (got, u)  # bit for bit: the same C, the same IEEE doubles


@pytest.fixture(scope="module")
def arm3(built):
    require_tool("cmake", "pkg-config", "cc", "g++")
    kernel = built("arm3")
    rng = np.random.default_rng(7)
    x = rng.uniform(-1.0, 1.0, (5, kernel.nq))
    stdin = " ".join(v.hex() for v in x.ravel())
    u = np.asarray(kernel.computed_torque(kernel.default_gains(), *x), dtype=float)
    return kernel, stdin, u


def test_add_subdirectory_with_target_clones(arm3, tmp_path: Path) -> None:
    """``NAME_TARGET_CLONES=ON``: with GCC on x86-64 glibc the library holds the AVX and
    AVX-512 clones of the expression code and NAME_sincos (elsewhere CMake warns and builds
    the portable code); either way the law's numbers are the Python kernel's bit for bit."""
    kernel, stdin, u = arm3
    src = _consumer(kernel.name, tmp_path / "src")
    _run(["cmake", "-S", str(src), "-B", str(tmp_path / "b"), "-DMODE=subdirectory",
          f"-DBUILD={kernel.out_dir}", f"-DROBOT={kernel.name}",
          f"-D{kernel.name.upper()}_TARGET_CLONES=ON", "-DCMAKE_C_COMPILER=gcc"])
    _run(["cmake", "--build", str(tmp_path / "b")])
    _check(_run([str(tmp_path / "b" / "consumer")], input=stdin), kernel, stdin, u)
    if platform.machine() in ("x86_64", "AMD64") and platform.libc_ver()[0] == "glibc":
        (lib,) = (tmp_path / "b" / "kernel").glob("lib*.a")
        symbols = _run(["nm", str(lib)])
        for clone in (f"{kernel.name}_sincos.avx", f"{kernel.name}_sincos.avx512f"):
            assert clone in symbols, clone
        assert re.search(r"\.avx\n", symbols.replace(f"{kernel.name}_sincos.avx\n", ""))


def test_installed_package_and_pkg_config(arm3, tmp_path: Path) -> None:
    kernel, stdin, u = arm3
    name, prefix = kernel.name, tmp_path / "prefix"
    strict = "-Wall -Wextra -Werror -pedantic"
    _run(["cmake", "-S", str(kernel.out_dir), "-B", str(tmp_path / "lib"),
          f"-DCMAKE_INSTALL_PREFIX={prefix}", f"-D{name.upper()}_WITH_SIM=OFF",
          f"-D{name.upper()}_CONTROLLER_EXAMPLE=ON", f"-DCMAKE_C_FLAGS={strict}",
          f"-DCMAKE_CXX_FLAGS={strict}"])
    _run(["cmake", "--build", str(tmp_path / "lib")])
    _run(["cmake", "--install", str(tmp_path / "lib")])
    # the C++ control-loop example: 100,000 timed cycles against the simulated plant
    # (back to back), and the step settled (exit 0)
    out = _run([str(tmp_path / "lib" / "controller" / f"{name}_controller")])
    assert re.match(rf"{name}: 100000 cycles, update latency median [\d.]+ us, p99 [\d.]+ us, "
                    r"max [\d.]+ us\n", out), out
    assert (prefix / "include" / f"{name}.h").read_bytes() == \
        (kernel.out_dir / f"{name}.h").read_bytes()

    src = _consumer(name, tmp_path / "src")
    found = _run(["cmake", "-S", str(src), "-B", str(tmp_path / "b"), "-DMODE=package",
                  f"-DCMAKE_PREFIX_PATH={prefix}", f"-DROBOT={name}",
                  f"-DROBOT_UPPER={name.upper()}"])
    assert f"found {name} " in found and f": NQ {kernel.nq}, double" in found
    _run(["cmake", "--build", str(tmp_path / "b")])
    _check(_run([str(tmp_path / "b" / "consumer")], input=stdin), kernel, stdin, u)

    (pc,) = prefix.glob(f"lib*/**/pkgconfig/{name}.pc")
    env = {**os.environ, "PKG_CONFIG_PATH": str(pc.parent)}
    flags = _run(["pkg-config", "--cflags", "--libs", name], env=env).split()
    exe = tmp_path / "by-pkg-config"
    _run(["cc", "-std=c99", "-Wall", "-Werror", str(src / "consumer.c"), "-o", str(exe),
          *flags], env=env)
    _check(_run([str(exe)], input=stdin), kernel, stdin, u)
