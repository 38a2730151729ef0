"""``ctcgen.commands.regressor``: the base regressor's structural nonzeros that
identification accumulates, compiled or evaluated by CasADi's virtual machine."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import ctcgen
from ctcgen.commands import identify as ident

from helpers import ROOT, arm3_log

pytestmark = pytest.mark.filterwarnings("ignore::ctcgen.commands.identify.IdentificationWarning")


def test_the_compiled_regressor_gives_the_virtual_machine_s_numbers(tmp_path: Path,
                                                                    monkeypatch: pytest.MonkeyPatch
                                                                    ) -> None:
    """Y_b's structural nonzeros (ctcgen.commands.regressor) compiled with the host C
    compiler against CasADi's virtual machine at 500 random states of arm3: bit for bit
    (the same IEEE operations, no contraction), and scattered back they are the dense
    base regressor's every entry (its other entries are zero). A log identified with the
    compiled regressor (COMPILE_SAMPLES 0) gives the fit of the virtual machine's, bit
    for bit."""
    from ctcgen.commands import regressor
    from ctcgen.model.recursive import RecursiveFormulation

    desc = ctcgen.load_description(ROOT / "examples" / "arm3.yaml")
    form = RecursiveFormulation.of(desc)
    vm = regressor.sparse_regressor(form)
    compiled = vm.compiled()
    assert compiled.function is not vm.function  # it did compile
    assert vm.nnz < desc.nq * vm.nb  # arm3's Y_b has structural zeros
    rng = np.random.default_rng(5)
    q, qd, qdd = (rng.uniform(-2, 2, (500, 3)) for _ in range(3))
    values = vm.evaluate(q, qd, qdd)
    np.testing.assert_array_equal(compiled.evaluate(q, qd, qdd), values)
    np.testing.assert_array_equal(vm.dense(values), ident._base_regressor(form)(q, qd, qdd))
    path = tmp_path / "log.csv"
    arm3_log(path, 3000, derivatives=False)
    monkeypatch.setattr(ident, "COMPILE_SAMPLES", 10**12)
    by_vm = ctcgen.identify(desc, [path], consistent=False)
    monkeypatch.setattr(ident, "COMPILE_SAMPLES", 0)
    by_c = ctcgen.identify(desc, [path], consistent=False)
    for name in ("pi_b_ls", "std", "sigma", "rms_ls", "u_fit"):
        np.testing.assert_array_equal(getattr(by_c, name), getattr(by_vm, name), err_msg=name)
