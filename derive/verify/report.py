"""The verification report: ``generated/VERIFICATION.md`` and ``verification.json``."""

from __future__ import annotations

import json

import sympy as sp

from derive.model import decoupling
from derive.verify import paper, report_control
from derive.verify.consistency import Consistency
from derive.verify.verdict import Verdict

INTRO = (
    "T. D. Viet et al., \"Control of a 2-DOF omnidirectional mobile inverted pendulum\", "
    "J. Mech. Sci. Technol. 26(9) (2012) 2921-2928, DOI 10.1007/s12206-012-0710-2.\n\n"
    "Every printed equation (`derive/verify/paper.py`) is compared with the model derived "
    "from free-body diagrams, Kane's method and Lagrange's equations in `derive/`. "
    "A verdict is one of: holds exactly / holds under assumption N / holds to first "
    "order / does not hold (with the correct form and a numeric counterexample). "
    "Both sides of every printed relation are read. Two equations are the same only when "
    "they have the same solutions in every unknown they contain (coordinates, rates, "
    "accelerations, forces, reactions, wheel forces, voltages): one printed residual must "
    "be the derived one times a factor of the parameters alone, and a printed system must "
    "have the derived system's solution set (each system's general solution satisfies the "
    "other); `derive/verify/verdict.py` states what each kind of verdict claims. "
    "\"reduces to 0\" is an exact decision: with sin and cos of each angle as new "
    "variables, the numerator of the rational form is divided by sin^2 + cos^2 - 1 "
    "(`derive/symbolic/exact_zero.py`; a square root sqrt(G) becomes a variable w with w^2 = G, "
    "which "
    "holds on the model's domain |alpha|, |beta| < pi/2, `derive/symbolic/radicals.py`); "
    "\"zero at N random points\" is a 50-digit evaluation, reported where the exact "
    "reduction cannot decide. Assumptions that are readings of the paper rather than its "
    "numbered assumptions (the wheel layout of Fig. 3, the sensor travel inside Eq. 46) are "
    "named as such.\n"
)
WHEEL_NOTE = (
    "The force balance of Eq. 18 (which holds) gives `F2 - F3 = 2 F_y / sqrt(3)` with "
    "`F2 + F3 = 0`, so the y coefficient is `1/sqrt(3)`: the extracted \"1 over 3\" "
    "lost a radical, or the paper misprints it. With `1/3` the platform gets only "
    "`1/sqrt(3) = 0.577` of the commanded `F_y`."
)
DECOUPLING_NOTE = (
    "Coupled 3-D accelerations minus those of the two planar models (Eqs. 12-15), "
    "under assumption (3). With all angles, rates and forces of size eps the "
    "difference starts at eps^3; these are the eps^3 terms:\n"
)


def _key_sort(key: str) -> tuple[int, str]:
    num, _, reading = key.partition(":")
    return int(num), reading


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def verdict_rows(verdicts: dict[str, Verdict]) -> list[dict]:
    """Verdicts as plain data, in equation order."""
    rows = []
    for key in sorted(verdicts, key=_key_sort):
        v = verdicts[key]
        p = paper.PRINTED[key]
        rows.append({"equation": key, "number": p.number, "reading": p.reading,
                     "printed": p.text, "verdict": v.kind.value, "label": v.label,
                     "assumption": v.assumption, "method": v.method, "detail": v.detail,
                     "correct": v.correct, "counterexample": v.counterexample})
    return rows


def markdown(verdicts: dict[str, Verdict], consistency: list[Consistency]) -> str:
    """The whole report (the generator puts the banner above it)."""
    rows = verdict_rows(verdicts)
    counts: dict[str, int] = {}
    for r in rows:
        counts[r["label"]] = counts.get(r["label"], 0) + 1
    out = ["# Verification of Viet et al. 2012, equation by equation\n",
           INTRO,
           "Summary: " + "; ".join(f"{n} {k}" for k, n in sorted(counts.items())) + ".\n",
           "## Verdicts\n",
           "| Eq. | printed | verdict | how it was checked |", "|---|---|---|---|"]
    for r in rows:
        eq = r["equation"].replace(":", " (reading ") + (")" if r["reading"] else "")
        out.append(f"| {eq} | `{_cell(r['printed'])}` | {_cell(r['label'])} | "
                   f"{_cell(r['method'])} |")
    out += ["", "## Notes, correct forms and counterexamples\n"]
    for r in rows:
        extra = [s for s in (r["detail"], r["correct"] and f"correct form: {r['correct']}",
                             r["counterexample"] and f"counterexample: {r['counterexample']}")
                 if s]
        if extra:
            out.append(f"- **Eq. {r['equation']}**: " + "; ".join(extra))
    out += ["", "### The [?] coefficient of Eqs. 19-20\n", WHEEL_NOTE, ""]
    out += ["## Self-consistency of the derivation\n", "| check | result | detail |",
            "|---|---|---|"]
    out += [f"| {c.name} | {'ok' if c.ok else 'FAILED'} | {_cell(c.detail)} |"
            for c in consistency]
    out += ["", "## What the decoupling into two planes drops\n", DECOUPLING_NOTE]
    dt = decoupling.dropped_terms()
    for name, term in zip(("x''", "y''", "alpha''", "beta''"), dt.terms, strict=True):
        out.append(f"- `{name}`: `{sp.sstr(term)}`")
    out.append("")
    out += report_control.controller_section()
    out += report_control.linearization_section()
    return "\n".join(out)


def json_text(verdicts: dict[str, Verdict], consistency: list[Consistency], banner: str) -> str:
    """Machine-readable verdicts, with ``banner`` as ``_generated``."""
    data = {"_generated": banner,
            "paper_doi": "10.1007/s12206-012-0710-2",
            "verdicts": verdict_rows(verdicts),
            "consistency": [{"name": c.name, "ok": c.ok, "detail": c.detail}
                            for c in consistency]}
    return json.dumps(data, indent=2, sort_keys=True) + "\n"
