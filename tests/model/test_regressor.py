"""The regressors (u = Y pi, the Slotine-Li form, the base regressor) and the base
parameters: against the kernels they must reproduce, at many random states, and the
counts that theory gives for a planar 2R arm."""
from __future__ import annotations

import json
import subprocess
from pathlib import Path

import numpy as np
import pytest

import ctcgen
from ctcgen.cli import main
from ctcgen.commands.verify import relative_error, sample_states
from ctcgen.description import load_description
from ctcgen.model.recursive import RecursiveFormulation

from helpers import EXAMPLES, ROOT, require_tool

#: Y pi against the kernels it must reproduce: normwise relative, as ctcgen verify.
RTOL = 1e-10
STATES = 1000


def _two_r(gravity: str) -> str:
    """A planar 2R arm (axes z), COMs off the link lines; gravity in the plane (-y) or
    normal to it (-z); no friction, no armature."""
    return f"""
name: two_r
gravity: {gravity}
links:
  - {{name: l1, mass: 2.0, com: [0.3, 0.05, 0.0], inertia: {{ixx: 0.01, iyy: 0.02, izz: 0.03}}}}
  - {{name: l2, mass: 1.0, com: [0.2, -0.02, 0.0], inertia: {{ixx: 0.01, iyy: 0.01, izz: 0.02}}}}
joints:
  - {{name: j1, type: revolute, parent: world, child: l1, axis: [0, 0, 1]}}
  - {{name: j2, type: revolute, parent: l1, child: l2, origin: {{xyz: [0.6, 0, 0]}},
     axis: [0, 0, 1]}}
"""


@pytest.mark.parametrize("name", EXAMPLES)
def test_regressor_times_pi_is_inverse_dynamics(built, name: str) -> None:
    k = built(name)
    s = sample_states(k_desc(name), STATES, seed=3)
    Y = k.regressor(s["q"], s["qd"], s["qdd"])
    assert Y.shape == (len(s["q"]), k.nq, 13 * k.nq) and k.sizes["np"] == 13 * k.nq
    assert len(k.param_names) == 13 * k.nq and k.param_names[0].startswith("m_")
    u = k.inverse_dynamics(s["q"], s["qd"], s["qdd"])
    assert relative_error(Y @ k.default_params, u) <= RTOL
    # pi is the description's: the same as the formulation computes it
    np.testing.assert_array_equal(
        k.default_params, RecursiveFormulation.of(k_desc(name)).parameters())


@pytest.mark.parametrize("name", EXAMPLES)
def test_slotine_li_regressor_against_m_c_g_and_friction(built, name: str) -> None:
    """Y_sl pi = M qdd_r + C(q, qd) qd_r + G - u_f(qd), with the kernels' M, C, G, u_f."""
    k = built(name)
    rng = np.random.default_rng(4)
    s = sample_states(k_desc(name), STATES, seed=4)
    q, qd = s["q"], s["qd"]
    qd_r, qdd_r = qd + rng.uniform(-1, 1, qd.shape), rng.uniform(-10, 10, qd.shape)
    want = (np.einsum("nij,nj->ni", k.mass_matrix(q), qdd_r)
            + np.einsum("nij,nj->ni", k.coriolis_matrix(q, qd), qd_r)
            + k.gravity_vector(q) - k.friction_force(qd))
    got = k.regressor_sl(q, qd, qd_r, qdd_r) @ k.default_params
    assert relative_error(got, want) <= RTOL
    # with qd_r = qd and qdd_r = qdd it is the regressor
    np.testing.assert_allclose(k.regressor_sl(q, qd, qd, s["qdd"]),
                               k.regressor(q, qd, s["qdd"]), rtol=0, atol=1e-11)


@pytest.mark.parametrize("name", EXAMPLES)
def test_base_regressor_times_base_parameters_is_inverse_dynamics(built, name: str) -> None:
    k = built(name)
    b = k.base_parameters
    s = sample_states(k_desc(name), STATES, seed=5)
    Yb = k.base_regressor(s["q"], s["qd"], s["qdd"])
    Y = k.regressor(s["q"], s["qd"], s["qdd"])
    assert Yb.shape[2] == b.nb == k.sizes["nb"]
    np.testing.assert_array_equal(Yb, Y[:, :, list(b.columns)])  # a column selection
    u = k.inverse_dynamics(s["q"], s["qd"], s["qdd"])
    assert relative_error(Yb @ b.to_base(k.default_params), u) <= RTOL
    # any pi, not only the description's: Y pi = Yb pi_b (the map is exact)
    pi = np.random.default_rng(6).normal(size=b.n_params)
    assert relative_error(Yb @ b.to_base(pi), Y @ pi) <= RTOL
    manifest = json.loads((k.out_dir / "manifest.json").read_text())
    assert manifest["parameters"]["base"]["columns"] == list(b.columns)
    # no slower than Y: a column selection, CSE drops what is not selected
    ops = {f["name"]: f["operations"] for f in manifest["functions"]}
    assert ops["base_regressor"] <= ops["regressor"]


def k_desc(name: str):
    return load_description(ROOT / "examples" / f"{name}.yaml")


def _body_count(b) -> int:
    """How many base parameters come from body columns: the rank of the body columns
    (they come first in pi, so each kept one is independent of the earlier ones)."""
    return sum(1 for c in b.columns if c < 10 * (b.n_params // 13))


def test_planar_two_r_counts(tmp_path: Path) -> None:
    """The full ten parameters per body of a planar 2R arm: with gravity normal to the
    plane, ZZ1 + m2 l1^2, ZZ2, MX2, MY2 (4; the textbook 3 assumes each COM on its link
    line, MY2 = 0); with gravity in the plane also MX1 + l1 m2 and MY1 (6). The joint
    columns add viscous and Coulomb of each joint and the armature of j2; the armature of
    j1 is not identifiable apart from ZZ1 (its column is that of I_zz of l1)."""
    for gravity, inertial in (("[0, 0, -9.81]", 4), ("[0, -9.81, 0]", 6)):
        path = tmp_path / "two_r.yaml"
        path.write_text(_two_r(gravity))
        b = ctcgen.base_parameters(path)
        assert _body_count(b) == inertial, b.lines()
        joint = [b.names[c] for c in b.columns if c >= 20]
        assert joint == ["viscous_j1", "coulomb_j1", "viscous_j2", "coulomb_j2",
                         "armature_j2"]
        assert b.nb == inertial + 5
        line = b.lines()[[b.names[c] for c in b.columns].index("I_zz_l1")]
        assert "0.36 m_l2" in line and "armature_j1" in line  # ZZ1 + l1^2 m2 + armature


def test_lagrangian_formulation_still_gives_the_regressors(tmp_path: Path) -> None:
    """The SymPy Lagrangian provides no regressor: with --formulation lagrangian the
    regressors come from the recursive formulation (and say so)."""
    ctcgen.build(ROOT / "examples" / "double_pendulum.yaml", tmp_path / "dp",
                 formulation="lagrangian")
    k = ctcgen.load(tmp_path / "dp")
    chosen = {f["name"]: f["formulation"] for f in k.manifest["functions"]}
    assert chosen["mass_matrix"] == "lagrangian"
    assert chosen["regressor"] == chosen["base_regressor"] == "recursive"
    s = sample_states(k_desc("double_pendulum"), 100)
    assert relative_error(k.regressor(s["q"], s["qd"], s["qdd"]) @ k.default_params,
                          k.inverse_dynamics(s["q"], s["qd"], s["qdd"])) <= RTOL


def test_default_params_initializer_compiles_to_the_manifest_values(built, tmp_path) -> None:
    """NAME_DEFAULT_PARAMS and NAME_DEFAULT_BASE_PARAMS, in C, hold pi and pi_b."""
    k = built("arm3")
    main_c = tmp_path / "p.c"
    main_c.write_text(
        '#include <stdio.h>\n#include "arm3.h"\n'
        "static const double pi[ARM3_NP] = ARM3_DEFAULT_PARAMS;\n"
        "static const double pb[ARM3_NB] = ARM3_DEFAULT_BASE_PARAMS;\n"
        "int main(void) {\n  int i;\n"
        "  for (i = 0; i < ARM3_NP; ++i) printf(\"%.17g\\n\", pi[i]);\n"
        "  for (i = 0; i < ARM3_NB; ++i) printf(\"%.17g\\n\", pb[i]);\n  return 0;\n}\n")
    exe = tmp_path / "p"
    require_tool("cc")
    cc = subprocess.run(["cc", "-std=c99", "-Wall", "-Werror", f"-I{k.out_dir}", str(main_c),
                         "-o", str(exe)], capture_output=True, text=True)
    assert cc.returncode == 0, cc.stderr
    values = np.array(subprocess.run([str(exe)], capture_output=True, text=True,
                                     check=True).stdout.split(), dtype=float)
    np.testing.assert_array_equal(values[:k.sizes["np"]], k.default_params)
    np.testing.assert_array_equal(values[k.sizes["np"]:],
                                  k.base_parameters.to_base(k.default_params))


def test_header_lists_the_columns_and_the_base_map() -> None:
    header = (ROOT / "generated" / "arm3" / "arm3.h").read_text()
    assert " *   0-9: body base: m, mc_x, mc_y, mc_z, I_xx, I_xy, I_yy, I_xz, I_yz, I_zz\n" \
        in header
    assert " *   30-32: joint yaw: viscous, coulomb, armature\n" in header
    assert " *   b0 = I_zz_base + " in header
    assert all(len(line) <= 100 for line in header.splitlines())


def test_show_base_parameters(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    path = tmp_path / "two_r.yaml"
    path.write_text(_two_r("[0, 0, -9.81]"))
    assert main(["show", str(path), "--base-parameters", "-q"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].startswith("two_r: NP = 26 dynamic parameters") and "NB = 9 base" in out[0]
    assert "(4 of the bodies, 5 of the joints)" in out[0]
    rows = [line for line in out if line.startswith("b")]
    assert len(rows) == 9 and rows[0].startswith("b0 = I_zz_l1 + 0.36 m_l2")
    value = 0.03 + 2.0 * (0.3**2 + 0.05**2) + 0.36 * 1.0  # I_zz about the origin + l1^2 m2
    assert rows[0].endswith(f"= {value:.6g}")
    assert main(["show", str(path), "--base-parameters", "--latex", "-q"]) == 2
    assert "--latex does not apply to --base-parameters" in capsys.readouterr().err
