"""The jointly simplified planar closed loop equals plant(controller(state)).

Under assumption (3), with the controller's M, m, g equal to the plant's, Eq. 29's force makes
the plant's alpha'' exactly u/l + phi for any lhat (Eqs. 24-29). The generated
``closed_loop_planar`` relies on that; here it is checked against the composition of the
printed-equation-independent derivation (planar Newton-Euler with the force law substituted),
symbolically and numerically, and shown to fail when the assumption is lifted.
"""

from __future__ import annotations

import sympy as sp

from derive.codegen import casadi_functions as CF
from derive.codegen import spec as SP
from derive.control.closed_loop import planar_closed_loop
from derive.model import symbols as S
from derive.model.robot import paper
from derive.symbolic.exact_zero import zero_check


def _composition(full: bool):
    (xdd, add), (x, a, xd, ad) = SP.planar_expressions(full)
    (force, lhat_dot, x_e, e_b), (a_b, ad_b, lh_b), ref_b = SP.backstepping_expressions()
    exprs, state, ref = planar_closed_loop()
    to_state = {a_b: state[1], ad_b: state[3], lh_b: state[4],
                **dict(zip(ref_b, ref, strict=True))}
    plain = {x: state[0], a: state[1], xd: state[2], ad: state[3]}
    F = force.subs(to_state)
    accs = [e.subs(plain).subs(S.F_x, F) for e in (xdd, add)]
    return exprs, [accs[0], accs[1], lhat_dot.subs(to_state), F, x_e.subs(to_state),
                   e_b.subs(to_state)]


def test_closed_loop_equals_plant_of_controller():
    exprs, composed = _composition(full=False)
    joint = [exprs[2], exprs[3], exprs[4], exprs[5], exprs[6], exprs[7]]
    for mine, ref in zip(joint, composed, strict=True):
        check = zero_check(mine - ref, samples=8)
        assert check.zero, check


def test_the_cancellation_needs_assumption_3():
    """With rod inertia I (Eqs. 10-11), alpha'' is no longer u/l + phi."""
    exprs, composed = _composition(full=True)
    with_inertia = composed[1].subs({S.c: 0, S.k: 0})
    check = zero_check(exprs[3] - with_inertia, samples=4)
    assert not check.zero
    assert sp.Symbol("I", positive=True) in with_inertia.free_symbols or S.I in \
        with_inertia.free_symbols


def test_generated_closed_loop_evaluates_one_sin_and_one_cos():
    """The staged form (phi, x_e, e_b, B, rho, alphaddot) is translated once: sin(alpha) and
    cos(alpha) are shared by every output, as in the C (where gcc fuses them into one
    sincos)."""
    import casadi as ca  # noqa: PLC0415 - only this test needs it

    fun = CF.build(SP.spec("closed_loop_planar", paper()), paper())
    ops = [fun.instruction_id(i) for i in range(fun.n_instructions())]
    assert ops.count(ca.OP_SIN) == 1
    assert ops.count(ca.OP_COS) == 1
    assert ops.count(ca.OP_TAN) == 0


def test_staged_definitions_expand_to_the_closed_loop():
    from derive.control.closed_loop import staged_closed_loop  # noqa: PLC0415

    st = staged_closed_loop()
    names = [str(s) for s, _ in st.definitions]
    assert names == ["phi", "x_e", "e_b", "B", "rho", "alphaddot"]
    exprs, _, _ = planar_closed_loop()
    assert all(not (e.free_symbols & {s for s, _ in st.definitions}) for e in exprs)


def test_staged_controller_is_the_designed_law():
    """The generators' staged adaptive law equals the law built directly from the design."""
    from derive.control.closed_loop import staged_controller  # noqa: PLC0415
    from derive.symbolic.exact_zero import trig_reduce  # noqa: PLC0415

    exprs, state, ref = SP.backstepping_expressions()
    st = staged_controller()
    assert (st.state, st.reference) == (state, ref)
    for staged, direct in zip(st.expanded(), exprs, strict=True):
        assert trig_reduce(staged - direct).zero


def test_bench_references_compute_the_generated_closed_loop():
    """``bench/bench_c.py`` times the generated RHS against two references (the unsimplified
    expressions and the composition of generated functions); the ratio means something only
    if all three compute the same outputs."""
    import importlib.util  # noqa: PLC0415
    from pathlib import Path  # noqa: PLC0415

    import numpy as np  # noqa: PLC0415

    from omip.core import artifacts  # noqa: PLC0415

    path = Path(__file__).resolve().parents[3] / "bench" / "bench_c.py"
    spec = importlib.util.spec_from_file_location("bench_c", path)
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    joint = artifacts.function("closed_loop_planar")
    rng = np.random.default_rng(4)
    refs = (bench.unsimplified_closed_loop(), bench.composed_closed_loop())
    for _ in range(20):
        s = [rng.uniform(-1, 1), rng.uniform(-1.3, 1.3), rng.uniform(-2, 2), rng.uniform(-2, 2),
             rng.uniform(0.1, 1.5)]
        r = rng.uniform(-0.5, 0.5, 3)
        p = [rng.uniform(0.2, 2), rng.uniform(0.05, 1), rng.uniform(0.1, 1.5), 9.81,
             *rng.uniform(0.5, 8, 3)]
        want = np.concatenate([np.asarray(v).ravel() for v in joint(s, r, p)])
        for ref in refs:
            got = np.concatenate([np.asarray(v).ravel() for v in ref(s, r, p)])
            np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-9 * np.abs(want).max())
