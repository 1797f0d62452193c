"""The period's design: every law's inputs, formats and outputs with their bounds.

:func:`design` (the adaptive law), :func:`lqr_design` and :func:`outer_design` walk the
firmware's period for a robot's fixed values (:func:`values`) within :data:`ENVELOPE` and
return what :mod:`derive.codegen.fixed_point.emission` writes.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass
from fractions import Fraction

import mpmath
import numpy as np
import sympy as sp

from derive.codegen import controller_c
from derive.codegen import spec as SP
from derive.codegen.fixed_point.approximations import reciprocal, sincos
from derive.codegen.fixed_point.arithmetic import (
    COARSE_SEGMENT_RATIO,
    ENVELOPE,
    Builder,
    Q,
    _check,
    _ulp,
    frac_for,
)
from derive.codegen.fixed_point.translation import Y_SYM, one_reciprocal, translate
from derive.control import lqr
from derive.model.robot import Robot


def values(robot: Robot) -> dict:
    """The robot's parameters (exact) by ``omip_params`` field, and its guard's values."""
    return {k: Fraction(str(v)) for k, v in SP.defaults(robot).items()}


def envelope(robot: Robot) -> dict[str, float]:
    """:data:`ENVELOPE`'s bounds, the robot's own where named."""
    vals = values(robot)
    return {k: float(vals[b]) if isinstance(b, str) else float(b(vals)) if callable(b)
            else float(b) for k, (b, _, _) in ENVELOPE.items()}


@dataclass
class Output:
    """One output of the fixed-point step: C field, binary point, error bound, unit."""

    field: str
    frac: int
    bound: float
    unit: str
    meaning: str


@dataclass
class Design:
    """The fixed-point step: its C pieces and every input's and output's format."""

    inputs: dict[str, tuple[int, float, float]]
    outputs: list[Output]
    plane: Builder
    period: Builder
    notes: list[str]
    accel_frac: int = 0
    """The outer loop's acceleration reference's binary point (``plane_law_known``'s
    ``r[2]``)."""
    heading: Builder | None = None
    """The body of ``omip_q_heading`` (:func:`_heading_sincos`)."""


def _symbol_values(robot: Robot) -> dict:
    vals = values(robot)
    return {sym: sp.Rational(str(vals[name])) for sym, name in controller_c.FIELDS.items()}


STATE_INPUTS = (("alpha", "angle"), ("alphadot", "rate"), ("beta", "angle"),
                ("betadot", "rate"), ("lhat_x", "lhat"), ("lhat_y", "lhat"), ("psi", "psi"),
                ("psidot", "psidot"))
REFERENCE_INPUTS = (("alpha_r[0]", "angle"), ("alpha_r[1]", "rate"), ("alpha_r[2]", "accel"),
                    ("beta_r[0]", "angle"), ("beta_r[1]", "rate"), ("beta_r[2]", "accel"),
                    ("psi_r", "psi"))
OTHER_INPUTS = (("velocity[0]", "velocity"), ("velocity[1]", "velocity"), ("dt", "dt"))
"""The step's inputs (C field, :data:`ENVELOPE` key), in ``omip_q_state``,
``omip_q_reference`` and the arguments."""

PLATFORM_INPUTS = (("x", "position"), ("y", "position"), ("xdot", "velocity"),
                   ("ydot", "velocity"))
"""The LQR's further inputs, ``omip_q_platform``'s fields."""

LQR_INPUTS = (*(i for i in STATE_INPUTS if not i[0].startswith("lhat")), ("psi_r", "psi"),
              *PLATFORM_INPUTS)
"""What ``omip_q_lqr_period`` reads (the guard's inputs): the tilts, their rates, the
heading, the reference heading, the platform's position and velocity."""

FILTER_INPUTS = (("ref_x", "filter_angle"), ("refdot_x", "filter_rate"),
                 ("ref_y", "filter_angle"), ("refdot_y", "filter_rate"))
"""The outer loop's filter, ``omip_q_filter``'s fields."""

OUTER_INPUTS = (*LQR_INPUTS, *FILTER_INPUTS, ("dt", "dt"))
"""What ``omip_q_outer_period`` reads."""


def _input_format(bound: float) -> int:
    return min(30, frac_for(bound * (1 + 1e-9)))


@dataclass
class _Period:
    """What the period's pieces share: the builder, the robot's values, the blocks."""

    bld: Builder
    vals: dict
    env: dict
    fmt: dict
    table: controller_c.Constants
    parts: dict
    subs: dict

    def law(self, e: sp.Expr) -> sp.Expr:
        """A block's expression in the robot's numbers."""
        return self.table.back(e).xreplace(self.subs)

    def inp(self, c: str, key: str) -> Q:
        """The input ``c`` of :data:`ENVELOPE` class ``key``."""
        lo = 0.0 if key == "dt" else -self.env[key]
        return Q(c, self.fmt[key], lo, self.env[key], 0.0)


def _plane(pd: _Period, known_l: sp.Rational | None = None,
           refs: tuple[Q, Q, Q] | None = None) -> tuple[Builder, Q, Q | None, list[str]]:
    """One plane's law as the body of ``plane_law``: ``(builder, F, lhat_dot, notes)``.

    With ``known_l`` the law at that l (folded into the constants, no l^ rate: the outer
    loop's ``plane_law_known``); ``refs`` are the references ``r[0..2]`` as they come in
    (default: the envelope's inputs).
    """
    blk = pd.parts["plane"]
    inv = {v: k for k, v in blk.names.items()}
    fixed = {} if known_l is None else {inv["lhat"]: known_l}
    defs = [(sym, pd.law(e).xreplace(fixed)) for sym, e in blk.definitions]
    outs_law = [pd.law(e).xreplace(fixed) for e in blk.outputs]
    D, rewritten = one_reciprocal([e for _, e in defs] + outs_law)
    outs = rewritten[len(defs):]
    defs = [(sym, e) for (sym, _), e in zip(defs, rewritten, strict=False)]
    bld = Builder(prescale=pd.bld.prescale)
    f_l = pd.fmt["lhat"]
    names = {inv["angle"]: pd.inp("angle", "angle"), inv["rate"]: pd.inp("rate", "rate"),
             **dict(zip((inv["r[0]"], inv["r[1]"], inv["r[2]"]),
                        refs or (pd.inp("r[0]", "angle"), pd.inp("r[1]", "rate"),
                                 pd.inp("r[2]", "accel")), strict=True))}
    if known_l is None:
        names[inv["lhat"]] = Q("lhat", f_l, float(pd.vals["l_min"]), float(pd.vals["l_max"]),
                               _ulp(f_l))  # projected: the clamp's bounds rounded inwards
    ang = inv["angle"]
    names[sp.sin(ang)], names[sp.cos(ang)] = sincos(bld, names[ang], "the tilt's sine and cosine")
    # cos^2 = 1 - sin^2, exactly: the divisor's sin^2 serves, one product fewer
    pythagoras = {sp.cos(ang) ** 2: 1 - sp.sin(ang) ** 2}
    defs = [(sym, e.xreplace(pythagoras)) for sym, e in defs]
    outs = [e.xreplace(pythagoras) for e in outs]
    memo: dict = {}
    notes = []
    if D is not None:
        d = translate(bld, D, names, memo, "the divisor")
        names[Y_SYM] = reciprocal(bld, d, f"1/({sp.sstr(D)})")
        notes.append(f"one reciprocal, of {sp.sstr(D)} in [{d.lo:.4g}, {d.hi:.4g}]")
    for sym, e in defs:
        names[sym] = translate(bld, e, names, memo, str(sym))
    F = translate(bld, outs[0], names, memo, "F")
    if known_l is not None:
        return bld, F, None, notes
    bld.rounding = True  # l^'s rate: integrated, so rounded to nearest
    rate = translate(bld, outs[1], names, memo, "lhat_dot")
    bld.rounding = False
    return bld, F, rate, notes


def _max_abs(bld: Builder, qs: Sequence[Q], f: int, floor: int = 0) -> Q:
    """The largest ``|q|``, starting from ``floor``.

    Where one is known to exceed ``floor - 1``, the same value, and an analysis then knows it
    is at least ``floor``.
    """
    name = f"w{bld.count}"
    bld.count += 1
    bld.lines.append(f"int32_t {name} = INT32_C({floor});")
    for k, q in enumerate(qs):  # each magnitude once: the value the test compared is kept
        bld.lines.append(f"const int32_t {name}a{k} = omip_q_abs({q.c});")
        bld.lines.append(f"if ({name}a{k} > {name}) {{ {name} = {name}a{k}; }}")
    hi = max(q.amax for q in qs)
    return _check(Q(name, f, 0.0, hi, max(q.e for q in qs)), "the largest wheel force")


def _reach(hb, table, subs, fmax: float) -> list[float]:
    """Bounds of ``|F_x|, |F_y|, |N_z|`` and the wheels' when the largest is ``force_max``.

    The wheels are ``A (F_b0, F_b1, N_z)`` (linear: from the derived allocation), so
    ``(F_b, N_z) = A^+ F_w`` and ``|F| <= |F_b0| + |F_b1|``.
    """
    nz, fb0, fb1 = (sym for sym, _ in hb.definitions)  # N_z, F_b0, F_b1
    wheels = [table.back(e).xreplace(subs) for e in hb.outputs[1:]]
    with mpmath.workdps(40):  # the pseudo-inverse exactly enough, whatever LAPACK is installed
        A = mpmath.matrix([[sp.N(sp.diff(w, v), 45) for v in (fb0, fb1, nz)] for w in wheels])
        normal = A.T * A
        if abs(mpmath.det(normal)) < mpmath.mpf(10) ** -20:
            raise ArithmeticError("fixed point: the wheels do not determine the force and moment")
        pinv = mpmath.inverse(normal) * A.T
        G = np.array([float(sum(abs(pinv[i, j]) for j in range(pinv.cols)))
                      for i in range(3)]) * (1 + 1e-9)
    return [(G[0] + G[1]) * fmax] * 2 + [G[2] * fmax] + [fmax] * len(wheels)


def _clamp_c(c: str, lo: int, hi: int) -> str:
    return f"omip_q_clamp({c}, INT32_C({lo}), INT32_C({hi}))"


def _heading_sincos(pd: _Period) -> tuple[Builder, tuple[Q, Q]]:
    """The heading's sine and cosine by ``omip_q_heading(s->psi, hs)``: its body, (sin, cos).

    A function of its own, the same for every period: an analysis takes psi's range apart
    inside it (:func:`~derive.codegen.fixed_point.approximations.analysis_split`), and the
    pieces join at its return instead of multiplying the period's.
    """
    hb = Builder()
    s, c = sincos(hb, pd.inp("psi", "psi"), "the heading's sine and cosine")
    hb.lines += [f"hs[0] = {s.c};", f"hs[1] = {c.c};"]
    pd.bld.lines += ["int32_t hs[2];", "omip_q_heading(s->psi, hs);"]
    return hb, (Q("hs[0]", s.f, s.lo, s.hi, s.e), Q("hs[1]", c.f, c.lo, c.hi, c.e))


def _heading(pd: _Period, F: Sequence[Q], sc: tuple[Q, Q]) -> tuple[Q, list[Q]]:
    """The heading moment and the wheel forces (the body-frame turn and the allocation)."""
    hb = pd.parts["heading"]
    inv = {v: k for k, v in hb.names.items()}
    names = {inv["psi"]: pd.inp("s->psi", "psi"), inv["psidot"]: pd.inp("s->psidot", "psidot"),
             inv["psi_r"]: pd.inp("ref->psi_r", "psi"), inv["F[0]"]: F[0], inv["F[1]"]: F[1],
             inv["sc[0]"]: sc[0], inv["sc[1]"]: sc[1]}
    memo: dict = {}
    for sym, e in hb.definitions:
        names[sym] = translate(pd.bld, pd.law(e), names, memo, str(sym))
    heads = [translate(pd.bld, pd.law(e), names, memo, t)
             for e, t in zip(hb.outputs, hb.targets, strict=True)]
    return heads[0], heads[1:]


def _saturate(pd: _Period, pre: list[Q]) -> list[Q]:
    """``F, N_z`` and the wheel forces scaled down when a wheel is beyond ``force_max``.

    The scale is ``force_max / (largest wheel force)`` (``OMIP_FAULT_SATURATED``), the
    wheels are clamped to ``+-force_max``.

    The scale's relative error is the reciprocal's ``r`` plus roundings; near ``force_max``
    the two branches can part, by at most ``S e_w / force_max`` (``S`` the output's reach,
    :func:`_reach`).
    """
    bld = pd.bld
    fw = min(w.f for w in pre[3:])
    pre = pre[:3] + [bld.at(w, fw) for w in pre[3:]]
    fmax = float(pd.vals["force_max"])
    reach = _reach(pd.parts["heading"], pd.table, pd.subs, fmax)
    outs_c = [f"o{i}" for i in range(len(pre))]
    bld.lines.append(f"int32_t {', '.join(outs_c)};")
    # a wheel beyond the limit, each compared with it (not through the largest magnitude): the
    # same test, and the other branch then tells an analysis that every wheel is within it
    lim = bld.raw(fmax, fw, up=True)
    beyond = " || ".join(f"{w.c} > INT32_C({lim}) || {w.c} < -INT32_C({lim})" for w in pre[3:])
    bld.lines.append(f"if ({beyond}) {{")
    outer = (dict(bld.seen), dict(bld.scaled))  # the branch's locals are its own
    worst = _max_abs(bld, pre[3:], fw, lim + 1)  # here a wheel is beyond lim
    w_lo = fmax - worst.e
    split_from = len(bld.lines)
    y = reciprocal(bld, Q(worst.c, fw, w_lo, worst.hi, worst.e), "1/(largest wheel force)",
                   COARSE_SEGMENT_RATIO)
    fmax_q = bld.constant(pd.vals["force_max"])
    q = bld.product(fmax_q, y, fmax / worst.hi, fmax / w_lo, 0.0, "force_max/largest")
    rho = y.e * (w_lo - worst.e) + fmax_q.e / fmax + q.e / (fmax / worst.hi)
    scaled = [bld.product(x, q, -S, S, q.hi * x.e + S * rho, "saturated")
              for x, S in zip(pre, reach, strict=True)]
    # the reciprocal's pieces joined again before the outputs (one state a branch after it)
    bld.lines += [ln.replace("/*@ split", "/*@ merge") for ln in bld.lines[split_from:]
                  if ln.lstrip().startswith("/*@ split")]
    fout = [min(a.f, b.f) for a, b in zip(pre, scaled, strict=True)]
    for i, (v, f) in enumerate(zip(scaled, fout, strict=True)):
        c = bld.at(v, f).c
        lim = bld.raw(fmax, f, up=True)
        bld.lines.append(f"{outs_c[i]} = {_clamp_c(c, -lim, lim) if i >= 3 else c};")
    bld.lines += ["status |= OMIP_FAULT_SATURATED;", "} else {"]
    bld.seen, bld.scaled = dict(outer[0]), dict(outer[1])
    for i, (x, f) in enumerate(zip(pre, fout, strict=True)):
        bld.lines.append(f"{outs_c[i]} = {bld.at(x, f).c};")
    bld.lines.append("}")
    bld.seen, bld.scaled = outer
    final = []
    for i, (a, b, f, S) in enumerate(zip(pre, scaled, fout, reach, strict=True)):
        flip = S * (1 + worst.e / fmax) * worst.e / w_lo
        e = max(a.e + (_ulp(f) if f < a.f else 0), b.e + 2 * _ulp(f)) + flip
        lo, hi = (-fmax, fmax) if i >= 3 else (min(a.lo, -S), max(a.hi, S))
        final.append(_check(Q(outs_c[i], f, lo, hi, e), f"saturated output {i}"))
    return final


def _lhat_update(pd: _Period, rates: Sequence[Q]) -> list[Q]:
    """``clamp(l^ + dt l^', l_min, l_max)`` per plane, with products rounded to nearest.

    The step is clamped to the span first, so that the sum keeps l^'s own binary point (no
    bit of the state lost, nothing biased).
    """
    bld, vals = pd.bld, pd.vals
    f_l = pd.fmt["lhat"]
    lmin, lmax = float(vals["l_min"]), float(vals["l_max"])
    lmin_raw, lmax_raw = bld.raw(lmin, f_l, up=False), bld.raw(lmax, f_l, up=True)
    span = lmax - lmin
    dt = pd.inp("dt", "dt")
    out = []
    bld.rounding = True
    for lq, rq in zip(("lx", "ly"), rates, strict=True):
        inc = bld.mul(dt, rq, "dt lhat_dot")
        lim = bld.raw(span, inc.f, up=True)
        step = bld.at(bld.var(_clamp_c(inc.c, -lim, lim), inc.f, max(inc.lo, -span),
                              min(inc.hi, span), inc.e, "the l^ step"), f_l)
        total = bld.var(f"{lq} + {step.c}", f_l, lmin - span, lmax + span,
                        step.e + _ulp(f_l), "l^ + step")
        out.append(bld.var(_clamp_c(total.c, lmin_raw, lmax_raw), f_l, lmin, lmax,
                           total.e + _ulp(f_l), "the new l^"))
    bld.rounding = False
    return out


def _duty(pd: _Period, sc: tuple[Q, Q], wheels: Sequence[Q]) -> tuple[int, list[Q]]:
    """The motor duty cycles at one binary point, clipped to ``[-1, 1]``."""
    bld = pd.bld
    db = pd.parts["duty"]
    inv = {v: k for k, v in db.names.items()}
    names = {inv["v[0]"]: pd.inp("velocity[0]", "velocity"),
             inv["v[1]"]: pd.inp("velocity[1]", "velocity"),
             inv["psidot"]: pd.inp("s->psidot", "psidot"), inv["sc[0]"]: sc[0],
             inv["sc[1]"]: sc[1], **{inv[f"F_w[{i}]"]: w for i, w in enumerate(wheels)}}
    memo: dict = {}
    duties = [_wheel_duty(bld, pd.law(e), inv[f"F_w[{i}]"], names, memo, t)
              for i, (e, t) in enumerate(zip(db.outputs, db.targets, strict=True))]
    fd = min(*(q.f for q in duties), 29)
    duties = [bld.at(q, fd) for q in duties]
    one = 1 << fd
    for i, q in enumerate(duties):
        bld.lines.append(f"if ({q.c} > INT32_C({one}) || {q.c} < -INT32_C({one})) {{ "
                         f"duty[{i}] = {q.c} > 0 ? INT32_C({one}) : -INT32_C({one}); "
                         f"status |= OMIP_FAULT_SATURATED; }} else {{ duty[{i}] = {q.c}; }}")
    return fd, duties


def _wheel_duty(bld: Builder, e: sp.Expr, F: sp.Symbol, names: dict, memo: dict,
                what: str) -> Q:
    """One wheel's duty ``e``, its force ``F``'s terms as one product ``F T``.

    A motor's duty is ``F (k0 + k1 |w|) + k2 |F| w`` plus terms free of ``F`` (``w`` the
    wheel's clipped speed): written ``F T`` with ``T = k0 + k1 |w| + sign(F) k2 w``, two
    products a wheel (``K w`` of :func:`_signed_line`, ``F T``) instead of four. Sound as a
    product of the computed
    ``F~`` and ``T~``: where ``sign(F~)`` is ``sign(F)``, ``T~``'s error is that of its terms;
    where it is not, ``|F| + |F~| = |F~ - F| <= e_F``, so ``|F~ T~ - F T| <= e_F max|T|``,
    within the product's bound ``e_F max|T| + max|F| e_T``. Any other form: term by term.
    """
    plain, signed, rest = [], [], []
    for t in sp.Add.make_args(e):
        fs = sp.Mul.make_args(t)
        other = sp.Mul(*(a for a in fs if a not in (F, sp.Abs(F))))
        if F in other.free_symbols or (F in fs and sp.Abs(F) in fs):
            return translate(bld, e, names, memo, what)  # F beyond the first power
        (plain if F in fs else signed if sp.Abs(F) in fs else rest).append(other)
    if not plain and not signed:
        return translate(bld, e, names, memo, what)
    Fq = names[F]
    T = _signed_line(bld, plain, signed, F, names, memo, what)
    if T is None:
        parts = []
        if plain:
            parts.append(translate(bld, sp.Add(*plain), names, memo, what))
        if signed:
            parts.append(bld.negate_if(translate(bld, sp.Add(*signed), names, memo, what),
                                       Fq))
        T = parts[0] if len(parts) == 1 else bld.add(parts[0], parts[1], 1, what)
    out = bld.mul(Fq, T, what)
    if rest:
        out = bld.add(out, translate(bld, sp.Add(*rest), names, memo, what), 1, what)
    return out


def _signed_line(bld: Builder, plain: list, signed: list, F: sp.Symbol, names: dict,
                 memo: dict, what: str) -> Q | None:
    """``T = k0 + K w`` of :func:`_wheel_duty`: one product, ``K`` chosen by two signs.

    ``K`` is one of four constants by the signs of ``w`` and ``F``, when every term of ``T``
    but ``k0`` is ``k w``, ``k |w|`` or, in ``signed`` (times ``sign(F)``), one of those, for
    one ``w``; else ``None``.

    A sign of ``w~`` that is not ``w``'s changes ``K``, but then ``|w| + |w~| <= e_w`` and
    ``|K~ w~ - K w| <= max|K| e_w``: within the product's bound. ``F``'s sign: as in
    :func:`_wheel_duty`.
    """
    k0, line, w = sp.Integer(0), [], None
    for t, by_f in [*((t, False) for t in plain), *((t, True) for t in signed)]:
        if t.is_number:
            if by_f:
                return None
            k0 += t
            continue
        k = sp.Mul(*(a for a in sp.Mul.make_args(t) if a.is_number))
        rest = t / k
        by_w = isinstance(rest, sp.Abs)
        base = rest.args[0] if by_w else rest
        if w is None:
            w = base
        if base != w or base.is_number:
            return None
        line.append((k, by_w, by_f))
    if w is None:
        return None
    wq = translate(bld, w, names, memo, what)
    Fq = names[F]
    ks = {(sw, sf): sum((k * (sw if by_w else 1) * (sf if by_f else 1)
                         for k, by_w, by_f in line), sp.Integer(0))
          for sw in (1, -1) for sf in (1, -1)}
    f = frac_for(max(abs(float(v)) for v in ks.values()))
    qs = {key: bld.constant(v, f) for key, v in ks.items()}

    def pick(sw: int) -> str:
        return f"({Fq.c} < 0 ? {qs[(sw, -1)].c} : {qs[(sw, 1)].c})"

    kq = bld.var(f"({wq.c} < 0 ? {pick(-1)} : {pick(1)})", f,
                 min(float(v) for v in ks.values()), max(float(v) for v in ks.values()),
                 max(q.e for q in qs.values()), "the duty's slope")
    out = bld.mul(kq, wq, what)
    return out if k0 == 0 else bld.add(bld.constant(k0), out, 1, what)


def _prescales(blds: Sequence[Builder]) -> dict[tuple[str, str], int]:
    """:attr:`Builder.prescale` for another walk.

    The products with a constant whose every use shifts them right by the same ``k``.
    """
    lines = [line for b in blds for line in b.lines]
    out = {}
    for b in blds:
        for name, key in b.const_products.items():
            uses = [line for line in lines if re.search(rf"\b{name}\b", line)
                    and not line.startswith(f"const int32_t {name} = ")]
            n = sum(len(re.findall(rf"\b{name}\b", line)) for line in uses)
            ks = [int(k1 or k2) for line in uses for k1, k2 in
                  re.findall(rf"omip_q_asr\({name}, (\d+)\)|\({name} >> (\d+)\)", line)]
            if n and len(ks) == n and len(set(ks)) == 1:
                out[key] = ks[0]
    return out


def design(robot: Robot) -> Design:
    """The fixed-point period: analysis and C of ``omip_q_period`` for ``robot``.

    Walked twice: the second walk writes the products that the first one only ever shifted
    right with their constants already shifted (:attr:`Builder.prescale`).
    """
    first = _design(robot, {})
    pre = _prescales([first.plane, first.period])
    return _design(robot, pre) if pre else first


def _design(robot: Robot, prescale: dict) -> Design:
    env = envelope(robot)
    fmt = {k: _input_format(v) for k, v in env.items()}
    table, parts = controller_c.blocks(robot)
    pd = _Period(Builder(prescale=prescale), values(robot), env, fmt, table, parts,
                 _symbol_values(robot))
    plane, F1, R1, notes = _plane(pd)
    bld = pd.bld
    bld.count = plane.count  # the period's locals are numbered after the plane law's
    F = [Q(c, F1.f, F1.lo, F1.hi, F1.e) for c in ("Fx", "Fy")]
    rates = [Q(c, R1.f, R1.lo, R1.hi, R1.e) for c in ("rx", "ry")]
    # each output stored as soon as it is known: fewer values live across the products
    # (fewer spills to the ATmega's stack)
    lhat_new = _lhat_update(pd, rates)
    bld.lines += [f"cmd->{f} = {q.c};" for f, q in
                  zip(("lhat_x", "lhat_y"), lhat_new, strict=True)]
    hb, sc = _heading_sincos(pd)
    Nz, wheels = _heading(pd, F, sc)
    final = _saturate(pd, [*F, Nz, *wheels])
    n = len(wheels)
    cmd = ["F_x", "F_y", "N_z", *(f"F_w[{i}]" for i in range(n))]
    bld.lines += [f"cmd->{f} = {q.c};" for f, q in zip(cmd, final, strict=True)]
    fd, duties = _duty(pd, sc, final[3:])
    units = ["N", "N", "N m", *(["N"] * n)]
    meanings = ["world-frame force, x", "world-frame force, y", "heading moment",
                *(f"wheel {i + 1}'s force" for i in range(n))]
    outputs = [Output(f, q.f, q.e, u, m) for f, q, u, m in
               zip(cmd, final, units, meanings, strict=True)]
    outputs += [Output(f, q.f, q.e, "m", f"the new l^, {ax}-plane") for f, q, ax in
                zip(("lhat_x", "lhat_y"), lhat_new, ("x", "y"), strict=True)]
    outputs += [Output(f"duty[{i}]", fd, q.e, "1", f"motor {i + 1}'s duty cycle")
                for i, q in enumerate(duties)]
    inputs = {}
    for field_, key in (*STATE_INPUTS, *REFERENCE_INPUTS, *OTHER_INPUTS):
        inputs[field_] = (fmt[key], 0.0 if key == "dt" else -env[key], env[key])
    plane.lines += [f"*F = {F1.c};", f"*lhat_dot = {R1.c};"]
    return Design(inputs, outputs, plane, bld, notes, heading=hb)


def lqr_design(robot: Robot) -> Design:
    """The fixed-point LQR period (``omip_q_lqr_period``) for ``robot``.

    Per axis ``F = -K (s, angle, s', angle')`` (:func:`derive.control.lqr.lqr_force`) with the
    robot's designed gain (``OMIP_ROBOT_DEFAULTS``' ``lqr_k_*``), then the same heading,
    allocation, saturation and duty cycles as :func:`design` (the motors' back-EMF at the
    platform's velocity). One walk: no prescaled constants.
    """
    env = envelope(robot)
    fmt = {k: _input_format(v) for k, v in env.items()}
    table, parts = controller_c.blocks(robot)
    pd = _Period(Builder(), values(robot), env, fmt, table, parts, _symbol_values(robot))
    bld = pd.bld
    gain = [sp.Rational(str(pd.vals[f"lqr_{n}"])) for n in lqr.LQR_GAINS]
    sym = sp.symbols("s angle v rate", real=True)
    law = lqr.lqr_force(gain, *sym)
    F = []
    for axis, fields in (("x", ("pl->x", "s->alpha", "pl->xdot", "s->alphadot")),
                         ("y", ("pl->y", "s->beta", "pl->ydot", "s->betadot"))):
        kinds = ("position", "angle", "velocity", "rate")
        env_q = {v: pd.inp(c, k) for v, c, k in zip(sym, fields, kinds, strict=True)}
        F.append(translate(bld, law, env_q, {}, f"F_{axis}"))
    hb, sc = _heading_sincos(pd)
    Nz, wheels = _heading(pd, F, sc)
    final = _saturate(pd, [*F, Nz, *wheels])
    fd, duties = _duty(pd, sc, final[3:])
    n = len(wheels)
    cmd = ["F_x", "F_y", "N_z", *(f"F_w[{i}]" for i in range(n))]
    bld.lines += [f"cmd->{f} = {q.c};" for f, q in zip(cmd, final, strict=True)]
    units = ["N", "N", "N m", *(["N"] * n)]
    meanings = ["world-frame force, x", "world-frame force, y", "heading moment",
                *(f"wheel {i + 1}'s force" for i in range(n))]
    outputs = [Output(f, q.f, q.e, u, m) for f, q, u, m in
               zip(cmd, final, units, meanings, strict=True)]
    outputs += [Output(f"duty[{i}]", fd, q.e, "1", f"motor {i + 1}'s duty cycle")
                for i, q in enumerate(duties)]
    inputs = {f: (fmt[k], -env[k], env[k]) for f, k in LQR_INPUTS}
    return Design(inputs, outputs, Builder(), bld, [], heading=hb)


def _outer_reference(pd: _Period, axis: str) -> tuple[Q, Q, Q]:
    """One axis's ``(ref, refdot, refddot)``.

    The command ``clip(-(k_p s + k_v s'), +-limit)`` and the filter's acceleration
    ``wn^2 (command - ref) - 2 zeta wn refdot``.
    """
    bld, vals = pd.bld, pd.vals
    k_p, k_v, wn, zeta, limit = (sp.Rational(str(vals[f"outer_{n}"])) for n in lqr.OUTER)
    s, v, c, r, rd = sp.symbols("s v c r rd", real=True)
    raw = translate(bld, -(k_p * s + k_v * v), {s: pd.inp(f"pl->{axis}", "position"),
                                              v: pd.inp(f"pl->{axis}dot", "velocity")}, {},
                    "the outer loop's command")
    lim = bld.raw(float(limit), raw.f, up=True)  # rounded inwards: within a unit
    clipped = bld.var(_clamp_c(raw.c, -lim, lim), raw.f, max(raw.lo, -float(limit)),
                      min(raw.hi, float(limit)), raw.e + _ulp(raw.f), "the clipped command")
    ref = pd.inp(f"f->ref_{axis}", "filter_angle")
    refdot = pd.inp(f"f->refdot_{axis}", "filter_rate")
    acc = translate(bld, wn**2 * (c - r) - 2 * zeta * wn * rd,
                    {c: clipped, r: ref, rd: refdot}, {}, "the filter's acceleration")
    return ref, refdot, acc


def _integrated(pd: _Period, x: Q, rate: Q, dt: Q, field_: str) -> Q:
    """``x + dt rate`` at ``x``'s binary point, the product rounded to nearest."""
    bld = pd.bld
    bld.rounding = True
    inc = bld.mul(dt, rate, f"dt {field_}'s rate")
    bld.rounding = False
    step = bld.at(inc, x.f)
    return bld.var(f"{x.c} + {step.c}", x.f, x.lo + inc.lo, x.hi + inc.hi, step.e + x.e,
                   f"the next {field_}")


def outer_design(robot: Robot) -> tuple[Design, Builder]:
    """The fixed-point outer loop (``omip_q_outer_period``) and its plane law.

    Per axis the reference of :func:`_outer_reference` into the backstepping law at the
    robot's known ``l`` (``plane_law_known``: l folded into its constants, no l^ rate), then
    the heading, allocation, saturation and duty cycles of :func:`design`, and the filter's
    states after ``dt`` (forward Euler, as the double's). One walk.
    """
    env = envelope(robot)
    fmt = {k: _input_format(v) for k, v in env.items()}
    table, parts = controller_c.blocks(robot)
    pd = _Period(Builder(), values(robot), env, fmt, table, parts, _symbol_values(robot))
    bld = pd.bld
    axes = {a: _outer_reference(pd, a) for a in ("x", "y")}
    accs = [acc for _, _, acc in axes.values()]
    f_acc = min(q.f for q in accs)
    accel = Q("r[2]", f_acc, min(q.lo for q in accs), max(q.hi for q in accs),
              max(q.e for q in accs) + _ulp(f_acc))
    refs = (pd.inp("r[0]", "filter_angle"), pd.inp("r[1]", "filter_rate"), accel)
    plane, F1, _, notes = _plane(pd, known_l=sp.Rational(str(pd.vals["l"])), refs=refs)
    bld.count = max(bld.count, plane.count)
    calls = {"x": ("s->alpha", "s->alphadot", "Fx"), "y": ("s->beta", "s->betadot", "Fy")}
    for a, (ref, refdot, acc) in axes.items():
        angle, rate, out = calls[a]
        bld.lines.append(f"const int32_t r{a}[3] = {{{ref.c}, {refdot.c}, "
                         f"{bld.at(acc, f_acc).c}}};")
        bld.lines.append(f"plane_law_known({angle}, {rate}, r{a}, &{out});")
    F = [Q(c, F1.f, F1.lo, F1.hi, F1.e) for c in ("Fx", "Fy")]
    hb, sc = _heading_sincos(pd)
    Nz, wheels = _heading(pd, F, sc)
    final = _saturate(pd, [*F, Nz, *wheels])
    dt = pd.inp("dt", "dt")
    nxt = {}
    for a, (ref, refdot, acc) in axes.items():
        nxt[f"ref_{a}"] = _integrated(pd, ref, refdot, dt, f"ref_{a}")
        nxt[f"refdot_{a}"] = _integrated(pd, refdot, acc, dt, f"refdot_{a}")
    fd, duties = _duty(pd, sc, final[3:])
    n = len(wheels)
    cmd = ["F_x", "F_y", "N_z", *(f"F_w[{i}]" for i in range(n))]
    bld.lines += [f"cmd->{f} = {q.c};" for f, q in zip(cmd, final, strict=True)]
    bld.lines += [f"next->{f} = {q.c};" for f, q in nxt.items()]
    units = ["N", "N", "N m", *(["N"] * n)]
    meanings = ["world-frame force, x", "world-frame force, y", "heading moment",
                *(f"wheel {i + 1}'s force" for i in range(n))]
    outputs = [Output(f, q.f, q.e, u, m) for f, q, u, m in
               zip(cmd, final, units, meanings, strict=True)]
    outputs += [Output(f"next.{f}", q.f, q.e, "rad" if f.startswith("ref_") else "rad/s",
                       f"the filter's {f} after dt") for f, q in nxt.items()]
    outputs += [Output(f"duty[{i}]", fd, q.e, "1", f"motor {i + 1}'s duty cycle")
                for i, q in enumerate(duties)]
    plane.lines.append(f"*F = {F1.c};")
    inputs = {f: (fmt[k], 0.0 if k == "dt" else -env[k], env[k]) for f, k in OUTER_INPUTS}
    return Design(inputs, outputs, plane, bld, notes, f_acc, heading=hb), plane
