"""The firmware controller's C: parameter constants computed once, in ``omip_init``.

A microcontroller without a floating-point unit pays about 130 cycles for a multiplication
and 480 for a division (ATmega328P, avr-libc), so a step must not recompute what depends on
the parameters only: ``K1 + K2``, ``1 - K1^2``, ``g (M + m)``, the heading gains, the
allocation's ``1/(3L)``, the motor chain's ``R_a r_w / (K_t N_g eta V_s)`` and the like.

:meth:`Constants.hoist` finds them in the derived expressions themselves: every subexpression whose
symbols are all parameters (and that is not a lone symbol or a rational number, which the C
compiler folds) becomes a constant ``k[i]``; inside a sum or a product, the parameter-only
terms or factors are grouped into one. The expressions of the step, the heading, the wheels
and the motor duty (:func:`blocks`) share one table, so a constant used twice is computed
once; ``omip_init`` computes them from reciprocals of single parameters (:func:`init_code`).
The heading's sine and cosine are inputs of the heading and duty blocks, so that
``omip_period`` evaluates them once for both. The rewrite is checked exactly
(``tests/derive/codegen/test_controller_c.py``): substituting each constant's definition and
the heading's sine and cosine back gives the derived expression.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import sympy as sp

from derive.codegen import spec as SP
from derive.codegen.to_c import body
from derive.control import closed_loop, yaw
from derive.model import symbols as S
from derive.model.robot import Robot


class Constants:
    """The table of hoisted constants ``k0, k1, ...`` (definition in the parameters)."""

    def __init__(self, params: Iterable[sp.Symbol]) -> None:
        self.params = frozenset(params)
        self._table: dict[sp.Expr, sp.Symbol] = {}

    def _param_only(self, e: sp.Expr) -> bool:
        return e.free_symbols <= self.params

    def _constant(self, e: sp.Expr) -> sp.Expr:
        if e.is_Symbol or e.is_Rational or (-e).is_Symbol:
            return e
        if -e in self._table:  # a sign is free: -k, not a new constant
            return -self._table[-e]
        if e not in self._table:
            self._table[e] = sp.Symbol(f"k{len(self._table)}")
        return self._table[e]

    def hoist(self, e: sp.Expr) -> sp.Expr:
        """``e`` with every parameter-only subexpression replaced by its constant."""
        e = sp.sympify(e)
        if e.is_Atom:
            return e
        if self._param_only(e):
            return self._constant(e)
        if e.is_Add or e.is_Mul:
            fixed = [a for a in e.args if self._param_only(a)]
            rest = [self.hoist(a) for a in e.args if not self._param_only(a)]
            if len(fixed) > 1 or (fixed and not fixed[0].is_Atom):
                fixed = [self._constant(e.func(*fixed))]
            return e.func(*fixed, *rest)
        return e.func(*(self.hoist(a) for a in e.args))

    @property
    def definitions(self) -> list[tuple[sp.Symbol, sp.Expr]]:
        """``(k_i, definition)`` in the order of ``i``."""
        return [(k, e) for e, k in self._table.items()]

    def back(self, e: sp.Expr) -> sp.Expr:
        """``e`` with every constant replaced by its definition."""
        return sp.sympify(e).xreplace(dict(self.definitions))


@dataclass(frozen=True)
class Block:
    """One generated piece of the step: derived expressions, C names of inputs and outputs.

    ``definitions`` are staged intermediates (name, expression), as in
    :func:`derive.codegen.to_c.body`; ``original`` the expressions before hoisting (for the
    exact check).
    """

    definitions: tuple[tuple[sp.Symbol, sp.Expr], ...]
    outputs: tuple[sp.Expr, ...]
    names: dict
    targets: tuple[str, ...]
    original: tuple[sp.Expr, ...]


FIELDS = {S.M: "M", S.m: "m", S.g: "g", S.K1: "K1", S.K2: "K2", S.lam: "lambda",
          S.L: "L", S.I_z: "I_z", S.yaw_wn: "yaw_wn", S.yaw_zeta: "yaw_zeta", S.r_w: "r_w",
          S.N_g: "N_g", S.eta: "eta", S.K_t: "K_t", S.R_a: "R_a", S.V_s: "V_s"}
"""The parameters the constants are made of, and their ``omip_params`` fields."""


def _staged(table: Constants, defs, outs, names, targets, expand: bool) -> Block:
    original = tuple(sp.sympify(e) for _, e in defs) + tuple(sp.sympify(e) for e in outs)
    grow = sp.expand if expand else sp.sympify
    return Block(tuple((sym, table.hoist(grow(e))) for sym, e in defs),
                 tuple(table.hoist(grow(e)) for e in outs), names, tuple(targets), original)


SIN_PSI, COS_PSI = sp.symbols("sin_psi cos_psi", real=True)
"""The heading's sine and cosine, computed once a period and shared by the step and the duty."""


def _shared_trig(e: sp.Expr, psi: sp.Symbol) -> sp.Expr:
    return sp.sympify(e).xreplace({sp.sin(psi): SIN_PSI, sp.cos(psi): COS_PSI})


def blocks(robot: Robot) -> tuple[Constants, dict[str, Block]]:
    """The hoisted blocks of the controller and their shared constant table.

    ``plane``: one plane's force and l^ rate (Eqs. 29, 43, 45); ``heading``: the heading
    moment, the body-frame force and the wheel forces; ``duty``: the motor duty cycles.
    Polynomial outputs (the heading, the wheels, the duty cycles are linear in their inputs)
    are expanded first, so that each term's parameter factor becomes one constant. The
    heading and the duty read the heading's sine and cosine as inputs (``sc[0]``, ``sc[1]``):
    one evaluation serves both in ``omip_period``.
    """
    table = Constants(FIELDS)
    st = closed_loop.staged_controller()
    plane_names = {**dict(zip(st.state, ("angle", "rate", "lhat"), strict=True)),
                   **{s: f"r[{i}]" for i, s in enumerate(st.reference)}}
    plane = _staged(table, st.definitions, st.outputs[:2], plane_names, ("*F", "*lhat_dot"),
                    expand=False)

    law = yaw.derive()
    psi = law.state[0]
    trig = {SIN_PSI: "sc[0]", COS_PSI: "sc[1]"}
    alloc, _ = SP.wheel_expressions(robot)
    n = len(alloc)
    N_z, F_bx, F_by = sp.symbols("N_z F_b0 F_b1", real=True)
    body_force = [_shared_trig(e.subs({S.F_x: sp.Symbol("F_x_in"), S.F_y: sp.Symbol("F_y_in")}),
                               psi) for e in law.body_force]
    heading_names = {psi: "psi", law.state[1]: "psidot", S.psi_r: "psi_r",
                     sp.Symbol("F_x_in"): "F[0]", sp.Symbol("F_y_in"): "F[1]", **trig}
    wheel_out = [e.subs({S.F_bx: F_bx, S.F_by: F_by, S.N_z: N_z}) for e in alloc]
    heading = _staged(table, ((N_z, law.moment), (F_bx, body_force[0]),
                              (F_by, body_force[1])),
                      [N_z, *wheel_out], heading_names,
                      ("*N_z_out", *(f"F_w[{i}]" for i in range(n))), expand=True)

    me = SP.motor_expressions(robot)
    duty_exprs = [_shared_trig(e, me.motion[2]) for e in me.duty]
    if any(me.motion[2] in e.free_symbols for e in duty_exprs):
        raise ValueError("the duty cycles depend on the heading other than by its sin and cos")
    duty_names = {me.motion[0]: "v[0]", me.motion[1]: "v[1]", me.motion[3]: "psidot", **trig,
                  **{f: f"F_w[{i}]" for i, f in enumerate(me.forces)}}
    duty = _staged(table, (), duty_exprs, duty_names, tuple(f"duty[{i}]" for i in range(n)),
                   expand=True)
    return table, {"plane": plane, "heading": heading, "duty": duty}


def _k_names(table: Constants) -> dict:
    return {k: f"k[{i}]" for i, (k, _) in enumerate(table.definitions)}


def code(block: Block, table: Constants, indent: str = "    ") -> str:
    """The C statements of ``block``: constants from ``k[]``, parameters from ``p->``."""
    names = {**{sym: f"p->{field}" for sym, field in FIELDS.items()}, **block.names,
             **_k_names(table)}
    return body(list(block.outputs), names, list(block.targets), indent=indent,
                definitions=block.definitions)


def init_code(table: Constants, indent: str = "        ") -> str:
    """The C statements of ``omip_init`` that fill ``ctl->k[]`` from ``params``.

    A constant never divides by a product: each parameter it divides by gets its reciprocal
    first (``inv_*``, one division by a number ``params_ok`` has found positive), so that no
    product of in-range parameters can underflow to a zero divisor. A constant that
    overflows (the reciprocal of a subnormal) is left to the step's tests of its results
    (``OMIP_FAULT_NONFINITE``), as before the constants were hoisted.
    """
    names = {sym: f"params->{field}" for sym, field in FIELDS.items()}
    n = len(table.definitions)
    divisors = sorted({pw.base for _, d in table.definitions for pw in d.atoms(sp.Pow)
                       if pw.exp.is_negative and pw.base in FIELDS}, key=sp.default_sort_key)
    inv = {b: sp.Symbol(f"inv_{FIELDS[b]}") for b in divisors}
    defs = [(inv[b], 1 / b) for b in divisors]
    exprs = [d.replace(lambda e: e.is_Pow and e.base in inv and e.exp.is_negative,
                       lambda e: inv[e.base] ** (-e.exp)) for _, d in table.definitions]
    return body(exprs, names, [f"ctl->k[{i}]" for i in range(n)], indent=indent,
                definitions=defs)


def documentation(table: Constants, width: int = 88) -> str:
    """A C comment listing every constant's definition (the struct's ``k[]``)."""
    lines = ["/* The constants of omip_controller.k, from the parameters (omip_init):"]
    for i, (_, d) in enumerate(table.definitions):
        text = f" *   k[{i}] = {sp.sstr(d)}"
        lines.append(text if len(text) <= width else text[:width - 3] + "...")
    return "\n".join([*lines, " */"])


def render(robot: Robot) -> dict[str, str]:
    """The template substitutions of ``omip_controller.c.in`` and ``omip.h.in``.

    Returns
    -------
    dict
        ``@N_K@`` (the number of constants), ``@K_DOC@``, ``@INIT_K@``, ``@PLANE_LAW@``,
        ``@HEADING@`` and ``@DUTY@``.
    """
    table, parts = blocks(robot)
    if not 0 < len(table.definitions) < 256:  # omip_init counts them down in a byte
        raise ValueError(f"{len(table.definitions)} controller constants: omip_init checks "
                         "from 1 to 255")
    return {"@PLANE_LAW@": code(parts["plane"], table),
            "@HEADING@": code(parts["heading"], table),
            "@DUTY@": code(parts["duty"], table, indent="        "),
            "@INIT_K@": init_code(table), "@K_DOC@": documentation(table),
            "@N_K@": str(len(table.definitions))}


def check(robot: Robot) -> Sequence[sp.Expr]:
    """Every hoisted expression minus its derived original, the constants substituted back.

    The heading's shared sine and cosine are put back as ``sin(psi)``, ``cos(psi)``. All must
    simplify to zero.
    """
    table, parts = blocks(robot)
    psi = yaw.derive().state[0]
    trig = {SIN_PSI: sp.sin(psi), COS_PSI: sp.cos(psi)}
    out = []
    for blk in parts.values():
        new = [e for _, e in blk.definitions] + list(blk.outputs)
        out += [table.back(a).xreplace(trig) - b.xreplace(trig)
                for a, b in zip(new, blk.original, strict=True)]
    return out
