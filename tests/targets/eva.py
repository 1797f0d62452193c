"""Frama-C's Eva on the fixed-point periods: runtime errors over the whole input envelope.

Not generated: analysis tooling. The entry point is written from ``omip_fixed.json`` (every
input of a period, ``omip_q_period``, ``omip_q_lqr_period`` or ``omip_q_outer_period``, over
its documented range, as ``Frama_C_int_interval``, or over all of ``int32_t``; every field it
does not take, any ``int32_t``), so it follows the generator. :func:`float_alarms` analyses
the single-precision controller the same way. The analysis reads the portable C (the
ATmega's assembly products and shifts and the word product are the same integers, checked on
the chips by ``test_on_target_fixed.py`` and on the host by ``test_word_product.py``).

What the interval domain cannot see is given to it, each part with its justification:

- the product kernels' contracts (``omip_q_mul`` within (a b 2^-32 - 2, a b 2^-32 + 2], the
  fast one within 511, the rounded one within one half, the square within 2 of a^2 2^-32 and
  not below -2): the generator's derivation (``derive/codegen/fixed_point/arithmetic.py``),
  checked against exact products by ``test_fixed_point_kernels.py`` and
  ``test_word_product.py``; Eva takes them as given (``-eva-use-spec``) instead of
  analysing the byte sums;
- where to take a range apart: the generated C carries ACSL ``split`` annotations (comments
  to a compiler; ``derive.codegen.fixed_point.approximations.analysis_split``) on each angle
  a sine and cosine reduce (pieces of ``ANALYSIS_PIECE``, the heading's at its quadrants) and
  on each reciprocal's divisor (its guess's segments, each in ``ANALYSIS_SUBSEGMENTS``). Eva
  analyses each piece apart, where one interval over the whole range would lose what the
  generator's reasoning keeps (that a Horner polynomial over a narrow argument is narrow,
  that a Newton step's ``d y`` is near 1). The pieces cover the range: splitting is exact,
  nothing is assumed.

:func:`alarms` runs it and returns each alarm as its source line and assertion.
"""

from __future__ import annotations

import json
import math
import re
import shutil
import subprocess
from pathlib import Path

CONTRACTS = r"""#include "__fc_builtin.h"
#include <stdint.h>
/*@ assigns \result \from a, b;
    ensures (long long)a * b / 4294967296 - 2 <= \result <= (long long)a * b / 4294967296 + 2; */
static int32_t omip_q_mul(int32_t a, int32_t b);
/*@ assigns \result \from a, b;
    ensures (long long)a * b / 4294967296 - 511 <= \result
            <= (long long)a * b / 4294967296 + 511; */
static int32_t omip_q_mul_fast(int32_t a, int32_t b);
/*@ assigns \result \from a, b;
    ensures (long long)a * b / 4294967296 - 1 <= \result <= (long long)a * b / 4294967296 + 1; */
static int32_t omip_q_mul_round(int32_t a, int32_t b);
/*@ assigns \result \from a;
    ensures -2 <= \result;
    ensures (long long)a * a / 4294967296 - 2 <= \result <= (long long)a * a / 4294967296 + 2; */
static inline int32_t omip_q_sq(int32_t a);
#include "omip_fixed.c"
"""
"""The kernels' contracts (module docstring), then the generated file itself."""

KERNELS = "omip_q_mul,omip_q_mul_fast,omip_q_mul_round,omip_q_sq"

_FIELDS = {"alpha": "s.alpha", "alphadot": "s.alphadot", "beta": "s.beta",
           "betadot": "s.betadot", "lhat_x": "s.lhat_x", "lhat_y": "s.lhat_y", "psi": "s.psi",
           "psidot": "s.psidot", "psi_r": "r.psi_r", "dt": "dt", "x": "pl.x", "y": "pl.y",
           "xdot": "pl.xdot", "ydot": "pl.ydot", "ref_x": "f.ref_x", "ref_y": "f.ref_y",
           "refdot_x": "f.refdot_x", "refdot_y": "f.refdot_y"}
LAWS = {"period": "omip_q_period(&s, &r, v, dt, &cmd, duty)",
        "lqr": "omip_q_lqr_period(&s, &pl, &r, &cmd, duty)",
        "outer": "omip_q_outer_period(&s, &pl, &f, &r, dt, &cmd, duty, &next)"}
"""Each fixed-point law's call in the entry point, by its ``omip_fixed.json`` section."""
_INDEXED = re.compile(r"(alpha_r|beta_r|velocity)\[(\d)\]")
_ALARM = re.compile(r"\[eva:alarm\] (\S+):(\d+): Warning: \n\s+(.+?)\n", re.S)


def missing() -> list[str]:
    """The tools this analysis lacks (empty: none)."""
    return [] if shutil.which("frama-c") else ["frama-c (Debian's frama-c-base)"]


def _target(name: str) -> str:
    m = _INDEXED.fullmatch(name)
    if m:
        return {"alpha_r": "r.alpha_r", "beta_r": "r.beta_r", "velocity": "v"}[m.group(1)] \
            + f"[{m.group(2)}]"
    return _FIELDS[name]


def entry_point(cdir: Path, whole: bool = False, law: str = "period") -> str:
    """The analysis's ``main``: every input of ``law`` over its documented range.

    Parameters
    ----------
    cdir : pathlib.Path
        A generated C tree.
    whole : bool, optional
        Every input over all of ``int32_t`` instead (the guard's business to refuse).
    law : str, optional
        A key of :data:`LAWS`: ``omip_q_period``, ``omip_q_lqr_period`` or
        ``omip_q_outer_period``. Every field the law does not take as an input is any
        ``int32_t`` too.

    Returns
    -------
    str
        The C source (the contracts, the generated file, ``main``).
    """
    meta = json.loads((cdir / "omip_fixed.json").read_text())
    inputs = meta["inputs"] if law == "period" else meta[law]["inputs"]
    lines = ["int main(void)", "{",
             "    omip_q_state s; omip_q_reference r; omip_q_command cmd;",
             "    omip_q_platform pl; omip_q_filter f, next;",
             "    int32_t v[2], dt, duty[OMIP_Q_N_WHEELS];"]
    every = [*_FIELDS.values(), *(f"r.{a}[{k}]" for a in ("alpha_r", "beta_r")
                                  for k in range(3)), "v[0]", "v[1]"]
    lines += [f"    {t} = Frama_C_int_interval({-2**31}, {2**31 - 1});" for t in every]
    for name, spec in inputs.items():
        lo = max(math.ceil(spec["low"] * 2**spec["frac"]), -2**31)
        hi = min(math.floor(spec["high"] * 2**spec["frac"]), 2**31 - 1)
        if not whole:
            lines.append(f"    {_target(name)} = Frama_C_int_interval({lo}, {hi});")
    lines += [f"    return {LAWS[law]};", "}", ""]
    return CONTRACTS + "\n".join(lines)


def alarms(cdir: Path, out: Path, precision: int = 2, whole: bool = False,
           first: bool = False, law: str = "period") -> list[tuple[int, str]]:
    """Eva's alarms on a fixed-point period over its whole envelope.

    Parameters
    ----------
    cdir : pathlib.Path
        A generated C tree.
    out : pathlib.Path
        A directory for the entry point.
    precision : int, optional
        ``-eva-precision``.
    whole : bool, optional
        Every input over all of ``int32_t`` (:func:`entry_point`).
    first : bool, optional
        Stop at the first alarm (``-eva-stop-at-nth-alarm 1``): whether there is one, fast.
    law : str, optional
        Which period (:data:`LAWS`).

    Returns
    -------
    list of (int, str)
        Each alarm's line in ``omip_fixed.c`` and its assertion, sorted.
    """
    cdir = Path(cdir).resolve()
    return [(line, text) for _, line, text in
            _run(entry_point(cdir, whole, law), cdir, out, precision, first,
                 ["-eva-use-spec", KERNELS])]


def _run(source: str, cdir: Path, out: Path, precision: int, first: bool,
         extra: list[str]) -> list[tuple[int, str]]:
    """Eva on ``source`` (its ``main``), the tree ``cdir`` on the include path."""
    out.mkdir(parents=True, exist_ok=True)
    main = out / "eva_main.c"
    main.write_text(source)
    stop = ["-eva-stop-at-nth-alarm", "1"] if first else []
    res = subprocess.run(["frama-c", "-eva", "-eva-precision", str(precision), *stop,
                          str(main), f"-cpp-extra-args=-I{cdir}", "-main", "main", *extra],
                         capture_output=True, text=True, check=False, cwd=out)
    text = res.stdout + res.stderr
    stopped = first and "[eva:alarm]" in text and "Plug-in eva aborted" in text
    if "ANALYSIS SUMMARY" not in text and not stopped:
        raise RuntimeError("Eva did not finish: " + text[-600:])
    return sorted({(m.group(1).rsplit("/", 1)[-1], int(m.group(2)),
                    " ".join(m.group(3).split())) for m in _ALARM.finditer(text)})


_PARAM = re.compile(r"in_range\(p->(\w+), (?:OMIP_R\(([-0-9.e]+)\)|p->\w+), "
                    r"OMIP_R\(([-0-9.e]+)\), \d\)")


def float_entry_point(cdir: Path) -> str:
    """The float controller's analysis ``main``, in single precision: ``omip_init`` with
    every parameter over the range ``params_ok`` reads (taken from that generated function:
    the one the controller checks), then ``omip_period`` with every input any 32 bits, NaN
    and the infinities among them, and each law.

    Parameters
    ----------
    cdir : pathlib.Path
        A generated C tree.

    Returns
    -------
    str
        The C source.
    """
    src = (Path(cdir) / "omip_controller.c").read_text()
    body = src[src.index("static int params_ok("):src.index("static int state_ok(")]
    ranges = {m.group(1): (float(m.group(2) or 0.0), float(m.group(3)))
              for m in _PARAM.finditer(body)}
    if len(ranges) < 20 or "l_max" not in ranges:
        raise ValueError(f"{cdir}: params_ok's ranges not found")
    lines = ['#include "__fc_builtin.h"', "#include <float.h>", '#include "omip.h"',
             "static float any_float(void)", "{",
             "    return Frama_C_float_interval(-FLT_MAX, FLT_MAX);", "}",
             "int main(void)", "{", "    omip_params p;", "    omip_controller ctl;",
             "    omip_state s;", "    omip_reference r;", "    omip_command c;",
             "    float v[2], dt, duty[OMIP_N_WHEELS];"]
    lines += [f"    p.{n} = Frama_C_float_interval({lo!r}f, {hi!r}f);"
              for n, (lo, hi) in ranges.items()]
    lines += ["    p.law = Frama_C_int_interval(0, 2);", "    /*@ split p.law; */",
              "    if (omip_init(&p, &ctl) != OMIP_OK) {", "        return 1;", "    }"]
    fields = ("alpha", "alphadot", "beta", "betadot", "lhat_x", "lhat_y", "psi", "psidot",
              "x", "y", "xdot", "ydot", "ref_x", "refdot_x", "ref_y", "refdot_y")
    lines += [f"    s.{f} = any_float();" for f in fields]
    lines += [f"    r.{a}[{k}] = any_float();" for a in ("alpha_r", "beta_r") for k in range(3)]
    lines += ["    r.psi_r = any_float();",
              "    v[0] = any_float();", "    v[1] = any_float();", "    dt = any_float();",
              "    return omip_period(&ctl, &s, &r, v, dt, &c, duty);", "}", ""]
    return "\n".join(lines)


def float_alarms(cdir: Path, out: Path, precision: int = 2,
                 special: str = "non-finite") -> list[tuple[str, int, str]]:
    """Eva's alarms on the single-precision ``omip_init`` and ``omip_period``
    (:func:`float_entry_point`), each as its file, line and assertion.

    Parameters
    ----------
    cdir : pathlib.Path
        A generated C tree.
    out : pathlib.Path
        A directory for the entry point.
    precision : int, optional
        ``-eva-precision``.

    Returns
    -------
    list of (str, int, str)
        Each alarm's file, line and assertion, sorted.
    """
    cdir = Path(cdir).resolve()
    sources = [str(cdir / f) for f in ("omip_controller.c", "omip_model.c")
               if (cdir / f).is_file()]
    return _run(float_entry_point(cdir), cdir, out, precision, False,
                ["-cpp-extra-args=-DOMIP_SINGLE", "-eva-split-return", "auto",
                 "-warn-special-float", special, *sources])


def enclosing(cdir: Path, name: str, line: int) -> str:
    """The function of the generated file ``name`` that line ``line`` lies in."""
    src = (Path(cdir) / name).read_text().splitlines()
    for k in range(min(line, len(src)) - 1, -1, -1):
        m = re.match(r"^(?:static )?(?:inline )?[\w ]+?\b(\w+)\(", src[k])
        if m and not src[k][:1].isspace() and not src[k].startswith("#"):
            return m.group(1)
    return "?"


FLOAT_PRECISION = 6
"""``-eva-precision`` of the float analysis: below it one uninitialised-read alarm in
``duty_core`` is left from states joined in ``step_core`` (a false one: ``sc`` is written
whenever the period reaches ``duty_core``), 40 s on one core."""


def main(argv: list[str] | None = None) -> int:
    """Print Eva's alarms on each fixed-point period (every input over all of ``int32_t``) or, with
    ``--float``, on the single-precision ``omip_init`` and ``omip_period`` (grouped by
    function): of ``generated/c``, or of the generated tree given as the argument (``derive
    generate --robot FILE --out DIR``)."""
    import collections  # noqa: PLC0415
    import sys  # noqa: PLC0415
    import tempfile  # noqa: PLC0415

    args = sys.argv[1:] if argv is None else argv
    floating = "--float" in args
    args = [a for a in args if a != "--float"]
    tree = Path(args[0]) if args else Path(__file__).resolve().parents[2] / "generated"
    if len(args) > 1 or not (tree / "c" / "omip_fixed.c").is_file():
        print(f"eva: {tree}: not a generated tree with a fixed-point controller "
              "(usage: python3 dev.py eva [--float] [TREE])", file=sys.stderr)
        return 2
    if missing():
        print(f"eva: {', '.join(missing())} not installed (python3 dev.py test installs it as "
              "root)", file=sys.stderr)
        return 2
    if floating:
        with tempfile.TemporaryDirectory() as tmp:
            found = float_alarms(tree / "c", Path(tmp), precision=FLOAT_PRECISION)
        kinds = collections.Counter(text.split(".")[0] for _, _, text in found)
        where = collections.Counter(enclosing(tree / "c", f, line) for f, line, _ in found)
        print(f"omip_init and omip_period (single precision) of {tree}, the parameters over "
              f"params_ok's ranges, every input any finite float: {len(found)} alarms")
        print("  by kind: " + ", ".join(f"{k} {n}" for k, n in kinds.most_common()))
        print("  by function: " + ", ".join(f"{k} {n}" for k, n in where.most_common()))
        for f, line, text in found:
            print(f"  {f}:{line}: {text}")
        return 0
    for law, call in LAWS.items():
        with tempfile.TemporaryDirectory() as tmp:
            found2 = alarms(tree / "c", Path(tmp), whole=True, law=law)
        print(f"{call.split('(')[0]} of {tree}, every input over all of int32_t (the "
              f"envelope's guard refuses what lies outside it): {len(found2)} alarms")
        for line, text in found2:
            print(f"  omip_fixed.c:{line}: {text}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
