"""ctcgen.model.formulation: hoist_trig reads sin(q_i) and cos(q_i) from the added
``trig`` input, and those of a law's q_ref from ``trig_q_ref`` (same values, exactly;
fewer instructions; nothing else changed),
count_operations counts what is emitted, cheapest picks the route with the fewest
operations, with every route's count (within kernel_form counted on the kernel's own
Function, the same counts, and that Function of the route taken), evaluate_states gives
the bits of a mapped call, and cholesky_solve factorises and solves in SX (L L^T on a
chain, L^T L without fill-in on a branching tree)."""
from __future__ import annotations

import casadi as ca
import numpy as np

from ctcgen.model.formulation import (
    cheapest,
    cholesky_solve,
    count_operations,
    evaluate_states,
    hoist_trig,
    kernel_form,
    trig_input,
    trig_inputs,
)


def _f() -> tuple[ca.Function, ca.SX, ca.SX]:
    q, qd = ca.SX.sym("q", 2), ca.SX.sym("qd", 2)
    out = ca.vertcat(ca.sin(q[0]) * qd[0] + ca.cos(q[1]) * ca.cos(q[0]),
                     ca.sin(q[1]) ** 2 + ca.sin(qd[1]))  # sin(qd) is not q's: kept
    return ca.Function("f", [q, qd], [out], ["q", "qd"], ["u"]), q, qd


def test_hoisted_trig_gives_the_same_values_exactly() -> None:
    f, _, _ = _f()
    g = hoist_trig(f)
    assert g.name_in() == ["q", "qd", "trig"] and trig_input(g) == 2 and trig_input(f) is None
    rng = np.random.default_rng(0)
    for _ in range(20):
        q, qd = rng.uniform(-4, 4, 2), rng.uniform(-4, 4, 2)
        trig = np.concatenate([np.cos(q), np.sin(q)])
        np.testing.assert_array_equal(np.array(g(q, qd, trig)), np.array(f(q, qd)))
    # sin q0, sin q1, cos q0, cos q1 become inputs; sin(qd1) stays an instruction
    assert count_operations(g) == count_operations(f) - 4
    ops = [g.instruction_id(k) for k in range(g.n_instructions())]
    assert ops.count(ca.OP_SIN) == 1 and ops.count(ca.OP_COS) == 0


def test_every_angle_input_is_hoisted_into_its_own_input() -> None:
    """A law of q and q_ref (feedforward's ID at the reference, pd_gravity's M(q_ref)):
    sin and cos of each come from its own input, appended after the others, q's first;
    a function with trig of q_ref only gets trig_q_ref alone. The values are the same
    bits as the unhoisted function's, and no sin or cos of either is left."""
    q, qd, q_ref = ca.SX.sym("q", 2), ca.SX.sym("qd", 2), ca.SX.sym("q_ref", 2)
    out = ca.vertcat(ca.sin(q_ref[0]) * ca.cos(q[1]) + ca.cos(q_ref[1]) * qd[0],
                     ca.sin(q[0]) - ca.sin(q_ref[1]) ** 2)
    f = ca.Function("f", [q, qd, q_ref], [out], ["q", "qd", "q_ref"], ["u"])
    g = hoist_trig(f)
    assert g.name_in() == ["q", "qd", "q_ref", "trig", "trig_q_ref"]
    assert trig_inputs(g) == [(3, "q"), (4, "q_ref")] and trig_input(g) == 3
    ops = [g.instruction_id(k) for k in range(g.n_instructions())]
    assert ops.count(ca.OP_SIN) == 0 and ops.count(ca.OP_COS) == 0
    assert count_operations(g) == count_operations(f) - 5  # sin, cos of q; of q_ref
    rng = np.random.default_rng(1)
    for _ in range(20):
        x, v, r = rng.uniform(-4, 4, (3, 2))
        got = g(x, v, r, np.concatenate([np.cos(x), np.sin(x)]),
                np.concatenate([np.cos(r), np.sin(r)]))
        np.testing.assert_array_equal(np.array(got), np.array(f(x, v, r)))
    ref_only = ca.Function("h", [q, q_ref], [ca.cos(q_ref) * q], ["q", "q_ref"], ["u"])
    assert hoist_trig(ref_only).name_in() == ["q", "q_ref", "trig_q_ref"]
    assert trig_input(hoist_trig(ref_only)) is None


def test_a_function_without_trig_of_q_is_returned_as_it_is() -> None:
    q = ca.SX.sym("q", 2)
    f = ca.Function("f", [q], [q * q], ["q"], ["o"])
    assert hoist_trig(f) is f
    x = ca.SX.sym("x")
    h = ca.Function("h", [x], [ca.sin(x)], ["x"], ["o"])  # no input named q
    assert hoist_trig(h) is h


def test_cheapest_picks_the_fewest_operations() -> None:
    q = ca.SX.sym("q", 2)
    plain = q[0] * q[0] + 2 * q[0] * q[1] + q[1] * q[1]
    factored = (q[0] + q[1]) ** 2
    route = cheapest([q], ["q"], {"plain": plain, "factored": factored})
    assert route.name == "factored" and route.expression is factored
    assert route.operations == {
        "plain": count_operations(ca.Function("p", [q], [plain])),
        "factored": count_operations(ca.Function("p", [q], [factored]))}
    assert route.operations["factored"] < route.operations["plain"]


def test_cheapest_counts_on_the_kernel_form_and_keeps_the_function_taken() -> None:
    """Within kernel_form, a candidate with the kernel's inputs is counted on the form's
    Function (here transposed and dense, its trig hoisted, as make_kernels emits it): the
    counts are those of the plain count, and the Route holds the form's Function of the
    route taken; a candidate on other inputs (the form says None) is counted plainly."""
    q, qd = ca.SX.sym("q", 2), ca.SX.sym("qd", 2)
    a = ca.horzcat(ca.vertcat(ca.sin(q[0]) * qd[1], 0), ca.vertcat(ca.cos(q[1]) * qd[0],
                                                                   ca.sin(q[0]) * qd[0]))
    b = ca.horzcat(ca.vertcat(ca.sin(q[0]) * qd[1] + 0 * qd[0], q[0] * q[1]),
                   ca.vertcat(ca.cos(q[1]) ** 2 * qd[0], ca.sin(q[0]) * qd[0] * qd[1]))
    candidates = {"a": a, "b": b}
    plain = cheapest([q, qd], ["q", "qd"], candidates)
    assert plain.function is None
    made: list[ca.Function] = []

    def form(sx: list[ca.SX], names: list[str], outs: list[ca.SX]) -> ca.Function | None:
        if names != ["q", "qd"]:
            return None
        made.append(hoist_trig(ca.Function("k", sx, ca.cse([ca.densify(outs[0].T)]),
                                           names, ["C"])))
        return made[-1]

    with kernel_form(form):
        route = cheapest([q, qd], ["q", "qd"], candidates)
        other = cheapest([qd, q], ["qd", "q"], candidates)
    assert route.operations == plain.operations == other.operations
    assert route.name == plain.name == "a" and route.function is made[0]
    assert other.function is None and len(made) == 2
    assert count_operations(route.function) == plain.operations["a"]


def test_evaluate_states_gives_the_bits_of_the_mapped_call() -> None:
    """f at N states, state by state into one array: the values of f.map(N), bit for bit,
    each state's (rows, cols) output as (cols, rows)."""
    q, qd = ca.SX.sym("q", 3), ca.SX.sym("qd", 3)
    Y = ca.densify(ca.vertcat(ca.horzcat(ca.sin(q) * qd[0], ca.cos(q[1]) * qd),
                              ca.horzcat(q * q[2], qd / (2 + ca.cos(q)))).T)  # (2, 6)
    f = ca.Function("Y", [q, qd], [Y])
    rng = np.random.default_rng(3)
    xs = [rng.uniform(-3, 3, (7, 3)) for _ in range(2)]
    out = evaluate_states(f, xs)
    assert out.shape == (7, 6, 2)
    mapped = np.array(f.map(7)(*[x.T for x in xs]))  # (2, 7 * 6)
    np.testing.assert_array_equal(out, mapped.reshape(2, 7, 6).transpose(1, 2, 0))


def _tree_spd(parents: list[int], seed: int) -> np.ndarray:
    """A random symmetric positive definite matrix with a tree's structure: entry (i, j)
    is 0 unless one of i, j is an ancestor of the other (what M(q) of a tree has)."""
    n = len(parents)
    rng = np.random.default_rng(seed)
    chain = [{i} for i in range(n)]  # each joint and its ancestors
    for i, p in enumerate(parents):
        if p >= 0:
            chain[i] |= chain[p]
    related = np.array([[j in chain[i] or i in chain[j] for j in range(n)] for i in range(n)])
    a = rng.normal(size=(n, n))
    m = np.where(related, a @ a.T, 0.0)
    return m + n * np.eye(n) * (1.0 + np.abs(m).sum(axis=1).max())  # diagonally dominant


def test_cholesky_solve_factorises_and_solves_a_chain_and_a_tree() -> None:
    for parents, ltl in (([-1, 0, 1, 2], False), ([-1, 0, 1, 0, 3, -1, 5], True)):
        n = len(parents)
        m_sx, b_sx = ca.SX.sym("M", n, n), ca.SX.sym("b", n)
        L_sx, x_sx = cholesky_solve(m_sx, b_sx, parents)
        f = ca.Function("f", [m_sx, b_sx], [L_sx, x_sx])
        m = _tree_spd(parents, seed=n)
        b = np.linspace(-1.0, 2.0, n)
        L, x = (np.array(v) for v in f(m, b))
        assert np.allclose(np.triu(L, 1), 0.0) and np.all(np.diag(L) > 0)
        assert np.allclose(L.T @ L if ltl else L @ L.T, m, rtol=1e-12, atol=1e-12 * m.max())
        assert np.allclose(x.ravel(), np.linalg.solve(m, b), rtol=1e-12, atol=1e-12)
        if ltl:  # no fill-in: L is zero wherever M is
            assert np.all(L[np.tril(m == 0.0)] == 0.0)
        # not positive definite: a diagonal entry that is not > 0 (what the C checks)
        L_bad = np.array(f(-m, b)[0])
        assert not np.all(np.diag(L_bad) > 0)
