"""Frama-C's Eva on the fixed-point period: runtime errors over the whole input envelope.

Not generated: analysis tooling. The entry point is written from ``omip_fixed.json`` (every
input of ``omip_q_period`` over its documented range, as ``Frama_C_int_interval``, or over
all of ``int32_t``), so it follows the generator. The analysis reads the portable C (the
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
           "psidot": "s.psidot", "psi_r": "r.psi_r", "dt": "dt"}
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


def entry_point(cdir: Path, whole: bool = False) -> str:
    """The analysis's ``main``: every input over its range, the tilts split by octant.

    Parameters
    ----------
    cdir : pathlib.Path
        A generated C tree.
    whole : bool, optional
        Every input over all of ``int32_t`` instead (the guard's business to refuse).

    Returns
    -------
    str
        The C source (the contracts, the generated file, ``main``).
    """
    inputs = json.loads((cdir / "omip_fixed.json").read_text())["inputs"]
    lines = ["int main(void)", "{",
             "    omip_q_state s; omip_q_reference r; omip_q_command cmd;",
             "    int32_t v[2], dt, duty[OMIP_Q_N_WHEELS];"]
    for name, spec in inputs.items():
        lo = max(math.ceil(spec["low"] * 2**spec["frac"]), -2**31)
        hi = min(math.floor(spec["high"] * 2**spec["frac"]), 2**31 - 1)
        if whole:
            lo, hi = -2**31, 2**31 - 1
        lines.append(f"    {_target(name)} = Frama_C_int_interval({lo}, {hi});")
    lines += ["    return omip_q_period(&s, &r, v, dt, &cmd, duty);", "}", ""]
    return CONTRACTS + "\n".join(lines)


def alarms(cdir: Path, out: Path, precision: int = 2, whole: bool = False,
           first: bool = False) -> list[tuple[int, str]]:
    """Eva's alarms on ``omip_q_period`` over its whole envelope.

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

    Returns
    -------
    list of (int, str)
        Each alarm's line in ``omip_fixed.c`` and its assertion, sorted.
    """
    cdir = Path(cdir).resolve()
    out.mkdir(parents=True, exist_ok=True)
    main = out / "eva_main.c"
    main.write_text(entry_point(cdir, whole))
    stop = ["-eva-stop-at-nth-alarm", "1"] if first else []
    res = subprocess.run(["frama-c", "-eva", "-eva-precision", str(precision), *stop,
                          str(main), f"-cpp-extra-args=-I{cdir}", "-main", "main",
                          "-eva-use-spec", KERNELS], capture_output=True, text=True,
                         check=False, cwd=out)
    text = res.stdout + res.stderr
    stopped = first and "[eva:alarm]" in text and "Plug-in eva aborted" in text
    if "ANALYSIS SUMMARY" not in text and not stopped:
        raise RuntimeError("Eva did not finish: " + text[-600:])
    return sorted({(int(m.group(2)), " ".join(m.group(3).split()))
                   for m in _ALARM.finditer(text)})


def main(argv: list[str] | None = None) -> int:
    """Print Eva's alarms on ``omip_q_period`` (every input over all of ``int32_t``): of
    ``generated/c``, or of the generated tree given as the one argument (``derive generate
    --robot FILE --out DIR``)."""
    import sys  # noqa: PLC0415
    import tempfile  # noqa: PLC0415

    args = sys.argv[1:] if argv is None else argv
    tree = Path(args[0]) if args else Path(__file__).resolve().parents[2] / "generated"
    if len(args) > 1 or not (tree / "c" / "omip_fixed.c").is_file():
        print(f"eva: {tree}: not a generated tree with a fixed-point controller "
              "(usage: python3 dev.py eva [TREE])", file=sys.stderr)
        return 2
    if missing():
        print(f"eva: {', '.join(missing())} not installed (python3 dev.py test installs it as "
              "root)", file=sys.stderr)
        return 2
    with tempfile.TemporaryDirectory() as tmp:
        found = alarms(tree / "c", Path(tmp), whole=True)
    print(f"omip_q_period of {tree}, every input over all of int32_t (the envelope's guard "
          f"refuses what lies outside it): {len(found)} alarms")
    for line, text in found:
        print(f"  omip_fixed.c:{line}: {text}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
