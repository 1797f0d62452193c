"""Square roots in the exact zero test, on the model's domain ``|alpha|, |beta| < pi/2``.

The universal-joint geometry brings radicals such as ``sqrt(1 - sin^2 a sin^2 b)`` (the norm
of the rod direction) and ``l_xz = l cos b / sqrt(1 - sin^2 a sin^2 b)``. With sines and
cosines as variables (:mod:`derive.symbolic.circle`) :func:`canonical` rewrites every
``base^(k/2)`` exactly, on that domain:

1. the base becomes one fraction ``N / D`` with ``sin^2 -> 1 - cos^2`` (squares of cosines
   stay visible);
2. even powers of cosines (positive on the domain) and of positive symbols leave the root;
3. what stays is ``sigma P / Q``; when ``Q != 1`` it must be certified positive on the domain
   (:func:`certified_positive`), and then ``sqrt(sigma P / Q) = sqrt(sigma P Q) / Q``;
4. each distinct radicand ``G = sigma P Q`` becomes one variable ``w`` with ``w^2 = G``.

A base that fails a step is left alone (the caller keeps it opaque). Every rewrite is an
identity on the domain, so a zero remainder after dividing by the ``w^2 - G`` and the circle
relations is a proof there; a nonzero one decides nothing (products of radicals may still
combine), which the caller records.
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from derive.symbolic.circle import CircleVariables


@dataclass(frozen=True)
class Radicals:
    """``expr`` with radicals replaced; ``relations`` are ``(w, G)`` with ``w^2 = G``."""

    expr: sp.Expr
    relations: tuple[tuple[sp.Dummy, sp.Expr], ...]


def certified_positive(poly: sp.Expr, circ: CircleVariables) -> bool:
    """True when ``poly`` (in the circle variables only) is positive for |angles| < pi/2.

    Certificate: with ``cos^2 -> 1 - sin^2``, ``poly = c0 + sum c_k m_k`` over monomials in
    sines and (linearly) cosines, all below 1 in magnitude on the domain except cosines at
    0; ``c0 > sum |c_k|``, or ``c0 >= sum |c_k|`` when every monomial has a sine, proves it.
    """
    circle = sorted(circ.sines | circ.cosines, key=str)
    reduced = sp.expand(circ.reduce(sp.expand(poly)))
    if not reduced.free_symbols <= set(circle):
        return False
    terms = sp.Poly(reduced, *circle).terms()
    c0 = sum((c for m, c in terms if not any(m)), sp.S.Zero)
    rest = [(m, c) for m, c in terms if any(m)]
    bound = sum((abs(c) for _, c in rest), sp.S.Zero)
    sines = [i for i, v in enumerate(circle) if v in circ.sines]
    strict = all(any(m[i] for i in sines) for m, _ in rest)
    return bool(c0 > 0 and (c0 > bound or (strict and c0 >= bound)))


def _split(base: sp.Expr, circ: CircleVariables) -> tuple[sp.Expr, sp.Expr, sp.Expr] | None:
    """``sqrt(base) = out * sqrt(G) / Q`` on the domain, as ``(out, G, Q)``, or None."""
    num, den = sp.fraction(sp.together(base))
    out, const, kept = sp.S.One, sp.S.One, []
    for part, sign in ((circ.to_cosines(num), 1), (circ.to_cosines(den), -1)):
        coeff, factors = sp.factor_list(part)
        const *= coeff**sign
        k = sp.S.One
        for f, e in factors:
            if f in circ.cosines or f.is_positive:  # |f| = f on the domain: squares leave
                out *= f ** (sign * (e // 2))
                k *= f ** (e % 2)
            else:
                k *= f**e
        kept.append(k)
    P, Q = sp.sign(const) * kept[0], kept[1]
    if Q != 1 and not certified_positive(Q, circ):
        if not certified_positive(-Q, circ):
            return None
        P, Q = -P, -Q  # P/Q = (-P)/(-Q) with the denominator positive
    return out * sp.sqrt(abs(const)), sp.expand(P * Q), Q


def canonical(expr: sp.Expr, circ: CircleVariables) -> Radicals:
    """Rewrite the square roots of ``expr`` (in circle variables); see the module docstring."""
    atoms = [p for p in expr.atoms(sp.Pow) if p.exp.is_Rational and p.exp.q == 2]
    reps, relations = {}, {}
    for atom in sorted(atoms, key=sp.default_sort_key):
        split = _split(atom.base, circ)
        if split is None:
            continue
        out, radicand, Q = split
        if radicand == 1:
            root = out / Q
        else:
            if radicand not in relations:
                relations[radicand] = sp.Dummy(f"w{len(relations)}")  # no assumptions: w^2 = G only
            root = out * relations[radicand] / Q
        reps[atom] = root ** atom.exp.p
    return Radicals(expr.xreplace(reps), tuple((w, g) for g, w in relations.items()))


def reduce_relations(expr: sp.Expr, relations: list[tuple[sp.Symbol, sp.Expr]]) -> sp.Expr:
    """The polynomial ``expr`` with ``v^2 -> r`` applied for each ``(v, r)`` in turn.

    Each ``r`` must be free of its own and of earlier variables (for the radicals and then
    the circles, ``w^2 -> G`` and ``c^2 -> 1 - s^2``); the relations then form a Groebner
    basis in lex order and the result is the unique remainder. Sparse ring arithmetic.
    """
    gens = [v for v, _ in relations]
    free = expr.free_symbols.union(*(r.free_symbols for _, r in relations))
    gens += sorted(free - set(gens), key=sp.default_sort_key)
    try:
        ring, *_ = sp.ring(gens, sp.QQ)
        p = ring.from_expr(expr)
    except (ValueError, sp.polys.polyerrors.CoercionFailed):  # e.g. pi, sqrt(3): general
        for v, rep in relations:
            if expr.has(v):
                expr = sp.rem(expr, v**2 - rep, v)
        return expr
    for i, (_, rep) in enumerate(relations):
        r = ring.from_expr(rep)
        powers = [ring.one]
        out = ring.zero
        for monom, coeff in p.terms():
            k = monom[i]
            while len(powers) <= k // 2:
                powers.append(powers[-1] * r)
            rest = (*monom[:i], k % 2, *monom[i + 1:])
            out += ring({rest: coeff}) * powers[k // 2]
        p = out
    return p.as_expr()
