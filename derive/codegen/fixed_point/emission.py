"""Writing ``omip_fixed.h``, ``omip_fixed.c`` and ``omip_fixed.json`` from the templates.

The C around the designed lines is in ``derive/codegen/templates/omip_fixed*.in``; the
ATmega's product routines are written here, column by column (:func:`_avr_product`).
"""

from __future__ import annotations

import json
import math

from derive.codegen.banner import banner, fill
from derive.codegen.fixed_point.arithmetic import ENVELOPE, MUL_DOC, MUL_FAST_CENTRE
from derive.codegen.fixed_point.period import (
    FILTER_INPUTS,
    OTHER_INPUTS,
    PLATFORM_INPUTS,
    REFERENCE_INPUTS,
    STATE_INPUTS,
    Design,
    design,
    lqr_design,
    outer_design,
    values,
)
from derive.model.robot import Robot


def _avr_byte(k: int) -> str:
    """The register of byte ``k`` of the product in :func:`_avr_product`.

    The upper word (bytes 4-7) ends in r30, r31, r26, r27; a lower byte shares its register
    with the byte three above it, which starts only once the lower one is done.
    """
    return "r27" if k == 7 else ("r26", "r30", "r31")[k % 3]


def _avr_product(name: str, first: int, centre: int, inline: bool = False) -> str:
    """The ATmega's routine ``name(a, b)``: the upper word of ``a b`` from some byte products.

    The byte products ``a_i b_j`` with ``i + j >= first``.

    Column by column: a product's low byte into byte ``i + j``, its high byte into the next,
    the carry into the one after (the first product moved, not added), in call-clobbered
    registers only (r26, r27, r30, r31: a call saves nothing), byte 7's register serving as
    the zero until column 5 starts it (then r1, cleared after its MUL). ``inline``: written
    where it is called (the ``call`` and ``ret``, 7 or 8 cycles, and the operands' moves into
    the call's registers saved, some 120 bytes of flash a call; a firmware links one law),
    unless the build defines ``OMIP_Q_SMALL``. With
    ``first = 0`` byte 3 starts at 0x80 (``+ 2^31``: rounding to nearest), otherwise bytes 4
    and 5 start at ``centre``; then the sign corrections ``-(a < 0) b - (b < 0) a``. The same
    sum as the portable C, so the same integer.
    """
    if centre >> 16:
        raise ValueError("the ATmega product: a centre of two bytes at most")
    reg = _avr_byte

    def value(k: int) -> int:  # what byte k starts at: 2^31 (rounding), or the centre
        if first == 0 and k == 3:
            return 0x80
        return centre >> (8 * (k - 4)) & 0xFF if k >= 4 else 0

    def start(k: int) -> str:
        return f"ldi {reg(k)}, 0x{value(k):02X}" if value(k) else f"clr {reg(k)}"

    held = {k for k in (first, first + 1) if k >= 1 and value(k)}  # bytes holding a value
    ops: list[list[str]] = [["clr r27", *(start(k) for k in sorted(held))]]  # r27: the zero
    for col in range(first, 7):
        if col + 2 < 7:
            ops.append([start(col + 2)])
            held.add(col + 2)
        for n, i in enumerate(range(max(0, col - 3), min(3, col) + 1)):
            line = [f"mul %{'ABCD'[i]}0, %{'ABCD'[col - i]}1"]
            carry = col > 0 and col in held
            if col > 0:  # the low byte: added, or moved into a byte not yet started
                line.append(f"{'add' if carry else 'mov'} {reg(col)}, r0")
            if carry or col + 1 in held:
                line.append(f"{'adc' if carry else 'add'} {reg(col + 1)}, r1")
                if col + 2 < 7:
                    line.append(f"adc {reg(col + 2)}, r27")
                elif col + 2 == 7:  # into byte 7: zero still for the column's first product
                    line += ["adc r27, r27"] if n == 0 else ["clr r1", "adc r27, r1"]
            else:
                line.append(f"mov {reg(col + 1)}, r1")
            held.update((col, col + 1))
            ops.append(line)
    w = [reg(k) for k in range(4, 8)]
    ops.append(["clr r1"])
    for x, y, label in (("%D0", "1", "1"), ("%D1", "0", "2")):
        ops.append([f"sbrs {x}, 7", f"rjmp {label}f"])
        ops.append([f"sub {w[0]}, %A{y}"] + [f"sbc {r}, %{'BCD'[n]}{y}"
                                               for n, r in enumerate(w[1:])])
        ops.append([f"{label}:"])
    ops.append([f"movw %A0, {w[0]}", f"movw %C0, {w[2]}"])
    body = "\n".join("        " + " ".join(f'"{o}\\n\\t"' for o in line) for line in ops)
    kind = "OMIP_Q_HOT" if inline else "__attribute__((noinline)) static"
    return f"""{kind} int32_t {name}(int32_t a, int32_t b)
{{
    __asm__(
{body}
        : "+r"(a) : "r"(b) : "r0", "r26", "r27", "r30", "r31");
    return a;
}}"""


def _wide_product(name: str, first: int, centre: int) -> str:
    """``name(a, b)`` from one 32 x 32 -> 64 product: :func:`_avr_product`'s integers.

    Bit for bit the byte sums, for a core that multiplies words (SMULL, a 64-bit host's IMUL).

    The byte products a formula drops, ``a_i b_j`` with ``i + j < first``, are ``a_i`` times
    ``b``'s low ``first - i`` bytes, one product for each ``i``: in 32 bits where it fits
    (``first - i <= 3``), in 64 otherwise. ``a b`` is ``ua ub - 2^32 ((a < 0) ub + (b < 0)
    ua)`` modulo 2^64, so the upper word of ``a b`` less them is the byte sums' upper word with
    the sign corrections: the same integer.
    """
    terms = []
    for i in range(first):
        mask = (1 << (8 * (first - i))) - 1
        byte = "(ua & 0xFFu)" if i == 0 else f"((ua >> {8 * i}) & 0xFFu)"
        if first - i <= 3:
            term = f"(uint64_t)({byte} * (ub & 0x{mask:X}u))"
        else:
            term = f"(uint64_t){byte} * ub"
        terms.append(term if i == 0 else f"({term} << {8 * i})")
    dropped = "\n        + ".join(terms)
    return f"""static int32_t {name}(int32_t a, int32_t b)
{{
    const uint32_t ua = (uint32_t)a, ub = (uint32_t)b;
    const uint64_t dropped = {dropped};
    const uint64_t p = (uint64_t)((int64_t)a * (int64_t)b);
    return (int32_t)((uint32_t)((p - dropped) >> 32) + {centre}u);
}}"""


def _runtime(fast: bool) -> str:
    """The C helpers before the period.

    ``templates/omip_fixed_runtime.c.in`` with the product's description and the ATmega's
    product routines in place, with ``omip_q_mul_fast`` (:data:`MUL_FAST_ULPS`) if the
    period uses it.
    """
    avr = [("the ATmega's MUL, column by column in call-clobbered registers, inline",
            _avr_product("omip_q_mul", 3, 2, inline=True))]
    if fast:
        avr.append((f"the six byte products with i + j >= 4, plus {MUL_FAST_CENTRE}, inline",
                    _avr_product("omip_q_mul_fast", 4, MUL_FAST_CENTRE, inline=True)))
    avr.append((("all sixteen byte products with 2^31 in byte 3, the upper word, the sign "
                 "corrections:\n * exactly floor((a b + 2^31) / 2^32)"),
                _avr_product("omip_q_mul_round", 0, 0)))
    code = "\n\n".join(f"/* {doc} */\n{fn}" for doc, fn in avr)
    portable = (f"\n/* the six byte products with i + j >= 4, plus {MUL_FAST_CENTRE} */\n"
                "static int32_t omip_q_mul_fast(int32_t a, int32_t b)\n{\n"
                f"    return omip_q_upper(a, b, 4, {MUL_FAST_CENTRE}u);\n}}\n") if fast else ""
    flag = "#define OMIP_Q_MUL_FAST 1 /* omip_q_mul_fast is here */\n" if fast else ""
    wide = [("the word product less the six byte products with i + j < 3, plus 2",
             _wide_product("omip_q_mul", 3, 2))]
    if fast:
        doc = f"the word product less the ten byte products with i + j < 4, plus {MUL_FAST_CENTRE}"
        wide.append((doc, _wide_product("omip_q_mul_fast", 4, MUL_FAST_CENTRE)))
    return fill("omip_fixed_runtime.c.in", {
        "MUL_DOC": MUL_DOC.replace("\n", "\n * "),
        "AVR": flag + "#if defined(__AVR__) && !defined(OMIP_Q_PORTABLE)\n" + code + "\n",
        "WIDE": "\n\n".join(f"/* {doc} */\n{fn}" for doc, fn in wide),
        "FAST_PORTABLE": portable})




def _input_doc(d: Design, told: set | None = None) -> list[str]:
    """One comment line per input: format, range, unit; each range's meaning once."""
    keys = dict((*STATE_INPUTS, *REFERENCE_INPUTS, *OTHER_INPUTS, *PLATFORM_INPUTS,
                 *FILTER_INPUTS))
    told, out = set() if told is None else told, []
    for name, (f, lo, hi) in d.inputs.items():
        key = keys[name]
        _, unit, meaning = ENVELOPE[key]
        line = f" *   {name:<14} Q{f:<3} [{lo:g}, {hi:g}] {unit}"
        out.append(line if key in told else f"{line}: {meaning}")
        told.add(key)
    return out


def _output_doc(d: Design) -> list[str]:
    out = []
    for o in d.outputs:
        unit = "" if o.unit == "1" else f" {o.unit}"
        out.append(f" *   {o.field:<14} Q{o.frac:<3} {o.meaning}, within {o.bound:.3g}{unit}")
    return out


def _guard(d: Design) -> str:
    """The envelope test of every input of ``d`` (true: an input is outside)."""
    guard = []
    for fld, (f, lo, hi) in d.inputs.items():
        c = (f"s->{fld}" if fld in dict(STATE_INPUTS) else
             f"pl->{fld}" if fld in dict(PLATFORM_INPUTS) else
             f"f->{fld}" if fld in dict(FILTER_INPUTS) else
             f"ref->{fld}" if fld in dict(REFERENCE_INPUTS) else fld)
        guard.append(f"{c} < INT32_C({math.ceil(lo * 2**f)}) || {c} > INT32_C("
                     f"{math.floor(hi * 2**f)})")
    return "\n        || ".join(guard)


def _zero_wheels(n: int, indent: str) -> str:
    """Every wheel's force and duty cycle set to zero, one statement each (no loop)."""
    return "\n".join(f"{indent}cmd->F_w[{k}] = 0;\n{indent}duty[{k}] = 0;" for k in range(n))


def _fracs(prefix: str, names) -> str:
    return "\n".join(f"#define {prefix}{k.upper().replace('[', '_').replace(']', '')} {f}"
                     for k, f in names)


def render(robot: Robot) -> dict[str, bytes]:
    """``c/omip_fixed.h``, ``c/omip_fixed.c`` and ``c/omip_fixed.json`` for ``robot``.

    Paths are relative to ``generated/``.
    """
    d = design(robot)
    lq = lqr_design(robot)
    ou, known = outer_design(robot)
    n = sum(1 for o in d.outputs if o.field.startswith("F_w"))
    units = {k: u for k, (_, u, _) in ENVELOPE.items()}
    keys = dict((*STATE_INPUTS, *REFERENCE_INPUTS, *OTHER_INPUTS, *PLATFORM_INPUTS,
                 *FILTER_INPUTS))
    vals = values(robot)
    f_l = d.inputs["lhat_x"][0]
    lmin = math.ceil(float(vals["l_min"]) * 2**f_l)
    lmax = math.floor(float(vals["l_max"]) * 2**f_l)
    told: set = set()
    doc_in, doc_out = _input_doc(d, told), _output_doc(d)
    platform = {k: v for k, v in lq.inputs.items() if k in dict(PLATFORM_INPUTS)}
    doc_lqr_in = _input_doc(Design(platform, [], lq.plane, lq.period, []), told)
    doc_lqr_out = _output_doc(lq)
    filt = {k: v for k, v in ou.inputs.items() if k in dict(FILTER_INPUTS)}
    doc_outer_in = _input_doc(Design(filt, [], ou.plane, ou.period, []), told)
    doc_outer_out = _output_doc(ou)
    fracs = _fracs("OMIP_Q_FRAC_", [(k, f) for k, (f, _, _) in d.inputs.items()]
                   + [(k, f) for k, (f, _, _) in (*platform.items(), *filt.items())])
    ofracs = _fracs("OMIP_Q_FRAC_OUT_", [(o.field, o.frac) for o in d.outputs])
    lfracs = _fracs("OMIP_Q_LQR_FRAC_OUT_", [(o.field, o.frac) for o in lq.outputs])
    lfracs += "\n" + _fracs("OMIP_Q_OUTER_FRAC_OUT_", [(o.field.replace(".", "_"), o.frac)
                                                      for o in ou.outputs])
    header = fill("omip_fixed.h.in", {
        "INPUTS": "\n".join(doc_in),
        "OUTPUTS": "\n".join(doc_out),
        "LQR_INPUTS": "\n".join(doc_lqr_in),
        "LQR_OUTPUTS": "\n".join(doc_lqr_out),
        "OUTER_INPUTS": "\n".join(doc_outer_in),
        "OUTER_OUTPUTS": "\n".join(doc_outer_out),
        "N_WHEELS": n,
        "FRACS": fracs,
        "OUT_FRACS": ofracs,
        "LAW_FRACS": lfracs,
    })
    if not lq.heading.lines == ou.heading.lines == d.heading.lines:
        raise AssertionError("fixed point: the periods' headings differ: one omip_q_heading")
    body_heading = "\n".join("    " + ln for ln in d.heading.lines)
    body_plane = "\n".join("    " + ln for ln in d.plane.lines)
    body = "\n".join("    " + ln for ln in d.period.lines)
    body_lqr = "\n".join("    " + ln for ln in lq.period.lines)
    body_outer = "\n".join("    " + ln for ln in ou.period.lines)
    body_known = "\n".join("    " + ln for ln in known.lines)
    guard_c, guard_lqr, guard_outer = _guard(d), _guard(lq), _guard(ou)
    source = fill("omip_fixed.c.in", {
        "RUNTIME": _runtime(any("omip_q_mul_fast(" in x for x in d.plane.lines + d.period.lines
              + lq.period.lines + ou.period.lines + known.lines + d.heading.lines)),
        "ANGLE_FRAC": d.inputs["alpha"][0],
        "RATE_FRAC": d.inputs["alphadot"][0],
        "LHAT_FRAC": f_l,
        "PLANE_LAW": body_plane,
        "HEADING": body_heading,
        "PSI_FRAC": d.inputs["psi"][0],
        "LHAT_MIN": lmin,
        "LHAT_MAX": lmax,
        "GUARD": guard_c,
        "PERIOD": body,
        "LQR_GUARD": guard_lqr,
        "LQR_PERIOD": body_lqr,
        "ACCEL_FRAC": ou.accel_frac,
        "PLANE_LAW_KNOWN": body_known,
        "OUTER_GUARD": guard_outer,
        "OUTER_PERIOD": body_outer,
        "ZERO_WHEELS": _zero_wheels(n, "    "),
    })
    meta = {"_generated": banner("derive/codegen/fixed_point/emission.py"),
            "about": "omip_fixed.c: each value an int32_t V meaning V 2^-frac; bound: the "
                     "largest distance of an output from the exact law at the same inputs",
            "inputs": {k: {"frac": f, "low": lo, "high": hi, "unit": units[keys[k]]}
                       for k, (f, lo, hi) in d.inputs.items()},
            "outputs": {o.field: {"frac": o.frac, "bound": o.bound, "unit": o.unit,
                                  "meaning": o.meaning} for o in d.outputs},
            "multiplications": {"plane_law": d.plane.muls, "omip_q_period": d.period.muls,
                                "omip_q_heading": d.heading.muls,
                                "omip_q_lqr_period": lq.period.muls,
                                "plane_law_known": known.muls,
                                "omip_q_outer_period": ou.period.muls},
            "notes": d.notes,
            "lqr": {"inputs": {k: {"frac": f, "low": lo, "high": hi, "unit": units[keys[k]]}
                               for k, (f, lo, hi) in lq.inputs.items()},
                    "outputs": {o.field: {"frac": o.frac, "bound": o.bound, "unit": o.unit,
                                          "meaning": o.meaning} for o in lq.outputs}},
            "outer": {"inputs": {k: {"frac": f, "low": lo, "high": hi, "unit": units[keys[k]]}
                                 for k, (f, lo, hi) in ou.inputs.items()},
                      "outputs": {o.field: {"frac": o.frac, "bound": o.bound, "unit": o.unit,
                                            "meaning": o.meaning} for o in ou.outputs}}}
    return {"c/omip_fixed.h": header.encode(), "c/omip_fixed.c": source.encode(),
            "c/omip_fixed.json": (json.dumps(meta, indent=2, sort_keys=True) + "\n").encode()}
