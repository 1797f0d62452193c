"""Benchmarks of the generated C, against their targets. Prints; asserts nothing.

Run: ``.venv/bin/python bench/bench_c.py``. Measures, in one run (timings: the best of three
runs of each harness, every column alike):

* ``omip_step`` (planes, heading, wheels, guard, projection; after ``omip_init``): ns per
  call (target <= 80),
  side by side with one call of the generated ``omip_backstepping`` alone;
* controller code size at ``-Os`` (target <= 4 KiB) and its stack (``-fstack-usage``;
  target: work memory + stack <= 512 B);
* the planar closed-loop right-hand side (plant + adaptive controller): the generated, jointly
  simplified ``omip_closed_loop_planar`` against CasADi's code generation of the unsimplified
  expressions (the reference; target: <= 0.6x). The generated C takes sin and cos from
  its own kernel (``derive/codegen/trig_kernel.py``), the reference from libm, so the simplification
  is also compared at equal trigonometry: the generated function built with libm
  (``-DOMIP_LIBM_TRIG``), and the reference built with the kernel. Beside them: the
  composition plant(controller(.)) of the generated, already tidied functions; a floor (same
  I/O, only libm's sincos and the three divisions the model needs); libm's sincos alone;
* full regeneration (derive, verify, emit) wall time (target <= 20 s).
"""

from __future__ import annotations

import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
CDIR = ROOT / "generated" / "c"

HARNESS = r"""
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <time.h>
#include "omip.h"
#include "omip_model.h"
static double now(void) { struct timespec ts; clock_gettime(CLOCK_MONOTONIC, &ts);
                          return ts.tv_sec + 1e-9 * ts.tv_nsec; }
int main(void) {
    const omip_params p = OMIP_ROBOT_DEFAULTS;
    omip_reference r = OMIP_REFERENCE_UPRIGHT;
    omip_state s = {0.2, 0.0, 0.1, 0.0, 0.3, 0.3, 0.0, 0.0};
    omip_command c;
    static omip_controller ctl;
    const long n = 5000000;
    volatile double sink = 0.0;
    double t0, t1, t2;
    long i;
    omip_real in[3], out[4], pb[6] = {@P_BACKSTEPPING@};
    if (omip_init(&p, &ctl) != OMIP_OK) {
        return 1;
    }
    t0 = now();
    for (i = 0; i < n; ++i) {
        s.alpha = 0.2 + 1e-9 * (double)(i & 1023);
        omip_step(&ctl, &s, &r, 0.001, &c);
        sink += c.F_x;
    }
    t1 = now();
    for (i = 0; i < n; ++i) {
        in[0] = 0.2 + 1e-9 * (double)(i & 1023); in[1] = 0.0; in[2] = 0.3;
        omip_backstepping(in, r.alpha_r, pb, out);
        sink += out[0];
    }
    t2 = now();
    printf("%.2f %.2f\n", 1e9 * (t1 - t0) / n, 1e9 * (t2 - t1) / n);
    return sink == 12345.0;
}
"""


CL_HARNESS = r"""
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <time.h>
#include "omip_internal.h"
int cl_composed(const double** arg, double** res, long long int* iw, double* w, int mem);
int cl_raw(const double** arg, double** res, long long int* iw, double* w, int mem);
int cl_raw_kernel(const double** arg, double** res, long long int* iw, double* w, int mem);
void floor_rhs(const double s[5], const double r[3], const double p[7], double ds[5],
               double out[3]);
void trig_only(const double s[5], const double r[3], const double p[7], double ds[5],
               double out[3]);
void closed_loop_libm(const omip_real s[5], const omip_real r[3], const omip_real p[7],
                      omip_real ds[5], omip_real out[3]);
static double now(void) { struct timespec ts; clock_gettime(CLOCK_MONOTONIC, &ts);
                          return ts.tv_sec + 1e-9 * ts.tv_nsec; }
int main(void) {
    const long n = 5000000;
    double s[5] = {0.0, 0.2, 0.0, 0.0, 0.5}, r[3] = {0.0, 0.0, 0.0};
    const double p[7] = {@P_CLOSED_LOOP@};
    double ds[5], out[3], w[400], F, xe, eb;
    long long int iw[10];
    const double *arg[3];
    double *res[4];
    volatile double sink = 0.0;
    double t[8];
    long i;
    arg[0] = s; arg[1] = r; arg[2] = p;
    res[0] = ds; res[1] = &F; res[2] = &xe; res[3] = &eb;
#define TIMED(k, call) t[k] = now(); for (i = 0; i < n; ++i) { \
        s[1] = 0.2 + 1e-9 * (double)(i & 1023); call; sink += ds[3]; }
    TIMED(0, omip_closed_loop_planar(s, r, p, ds, out))
    TIMED(1, cl_composed(arg, res, iw, w, 0))
    TIMED(2, cl_raw(arg, res, iw, w, 0))
    TIMED(3, floor_rhs(s, r, p, ds, out))
    TIMED(4, trig_only(s, r, p, ds, out))
    TIMED(5, closed_loop_libm(s, r, p, ds, out))
    TIMED(6, cl_raw_kernel(arg, res, iw, w, 0))
    t[7] = now();
    for (i = 0; i < 7; ++i) printf("%.2f ", 1e9 * (t[i + 1] - t[i]) / n);
    printf("\n");
    return sink == 12345.0;
}
"""


FLOOR = r"""
#include <math.h>
/* The same inputs and outputs with only what the model cannot avoid: one sin and cos of
 * alpha (gcc fuses them into one sincos call) and the three divisions, by cos(alpha), by
 * M + m sin^2(alpha) and by l: a lower bound for any closed-loop RHS of this plant on libm. */
void floor_rhs(const double s[5], const double r[3], const double p[7], double ds[5],
               double out[3])
{
    const double c = cos(s[1]), sn = sin(s[1]);
    const double ic = 1.0 / c, id = 1.0 / (p[0] + p[1] * sn * sn), rho = s[4] / p[2];
    ds[0] = s[2]; ds[1] = s[3]; ds[2] = sn * ic; ds[3] = id * p[1]; ds[4] = r[0] * p[6];
    out[0] = sn * rho; out[1] = r[1]; out[2] = r[2];
}

/* Only libm's sincos call, which the reference makes, with the same I/O: the loop, call and
 * trigonometry share of its timing, which no simplification can remove. */
void trig_only(const double s[5], const double r[3], const double p[7], double ds[5],
               double out[3])
{
    (void)r; (void)p;
    ds[3] = sin(s[1]); out[0] = cos(s[1]);
}
"""


def _with_values(source: str) -> str:
    """Table 1's ports, from the manifest, in the C harness (omip_params: the header's
    OMIP_ROBOT_DEFAULTS, the robot's values and designs)."""
    from omip.core.params import Params  # noqa: PLC0415

    paper = Params.paper()

    def c(values: list[float]) -> str:
        return ", ".join(repr(float(v)) for v in values)

    return (source.replace("@P_BACKSTEPPING@", c(paper.port_vector("backstepping")))
            .replace("@P_CLOSED_LOOP@", c(paper.port_vector("closed_loop_planar"))))


def _harness_c(fun, directory: Path) -> Path:
    """CasADi's C for ``fun``, sized for CL_HARNESS's work arrays."""
    import casadi as ca  # noqa: PLC0415

    assert fun.sz_w() <= 400
    assert fun.sz_iw() <= 10
    name = fun.name()
    gen = ca.CodeGenerator(f"{name}.c", {"with_header": False, "casadi_int": "long long int"})
    gen.add(fun)
    gen.generate(str(directory) + "/")
    return directory / f"{name}.c"


def composed_closed_loop():
    """plant(controller(.)) composed from the generated CasADi functions, one plane."""
    import casadi as ca  # noqa: PLC0415

    from omip.core import artifacts  # noqa: PLC0415

    s, r, p = ca.SX.sym("s", 5), ca.SX.sym("r", 3), ca.SX.sym("p", 7)
    M, m, l, g, K1, K2, lam = (p[i] for i in range(7))
    F, lhat_dot, xe, eb = artifacts.function("backstepping")(
        ca.vertcat(s[1], s[3], s[4]), r, ca.vertcat(M, m, g, K1, K2, lam))
    ddq = artifacts.function("planar_dynamics")(s[0:2], s[2:4], F, ca.vertcat(M, m, l, g))
    return ca.Function("cl_composed", [s, r, p], [ca.vertcat(s[2], s[3], ddq, lhat_dot), F, xe, eb])


def unsimplified_closed_loop():
    """The closed loop from unsimplified SymPy expressions (the reference): the
    plant's accelerations and the force law straight from ``sympy.solve`` of the derived
    free-body equations, the control law as designed, no simplification at all; CasADi gets
    them through ``derive.codegen.to_casadi`` (with its CSE)."""
    import casadi as ca  # noqa: PLC0415
    import sympy as sp  # noqa: PLC0415

    from derive.codegen.to_casadi import translate  # noqa: PLC0415
    from derive.control import backstepping as BS  # noqa: PLC0415
    from derive.model import planar  # noqa: PLC0415
    from derive.model import symbols as S  # noqa: PLC0415

    t = S.t
    mdl = planar.derive("xz")
    paper = {S.I: 0, S.c: 0, S.k: 0}
    eq_p, eq_r = mdl.eq_platform.subs(paper), mdl.eq_rod.subs(paper)
    xdd, add = S.x.diff(t, 2), S.alpha.diff(t, 2)
    acc = sp.solve([eq_p, eq_r], [xdd, add], dict=True)[0]
    # the controller's force law: u = l alpha'' - l phi with phi the l-free part, solved for F
    xdd_rod = sp.solve(eq_r, xdd)[0]
    a_dd = sp.solve(eq_p.subs(xdd, xdd_rod), add)[0]
    l_acc = sp.expand(S.l * a_dd)
    u_of_f, phi = l_acc.subs(S.l, 0), sp.diff(l_acc, S.l)
    u_sym = sp.Symbol("u", real=True)
    des = BS.derive()
    in_state = {BS.Xe: des.x_e, BS.Eb: des.e_b, BS.Phi: phi}
    force = sp.solve(sp.Eq(u_of_f, u_sym), S.F_x)[0].subs(u_sym, des.u_adaptive.subs(in_state))
    lhat_dot = des.lhat_dot.subs(in_state)

    s, r, p = ca.SX.sym("s", 5), ca.SX.sym("r", 3), ca.SX.sym("p", 7)
    env = {S.x: s[0], S.alpha: s[1], S.x.diff(t): s[2], S.alpha.diff(t): s[3],
           S.l_hat: s[4], S.x_r: r[0], S.x_r.diff(t): r[1], S.x_r.diff(t, 2): r[2],
           **{v: p[i] for i, v in enumerate((S.M, S.m, S.l, S.g, S.K1, S.K2, S.lam))}}
    plain = {k: sp.Symbol(f"_b{i}", real=True) for i, k in enumerate(
        sorted(env, key=lambda k: -sp.count_ops(k)))}
    exprs = [acc[xdd], acc[add], lhat_dot, force, des.x_e, des.e_b]
    exprs = [e.subs(plain) for e in exprs]
    f_sym = sp.Symbol("_F", real=True)
    exprs[0], exprs[1] = exprs[0].subs(S.F_x, f_sym), exprs[1].subs(S.F_x, f_sym)
    out = translate(exprs[3:], {plain[k]: v for k, v in env.items()})
    plant = translate(exprs[:3], {**{plain[k]: v for k, v in env.items()}, f_sym: out[0]})
    return ca.Function("cl_raw", [s, r, p], [
        ca.vertcat(s[2], s[3], plant[0], plant[1], plant[2]), *out])


def libm_closed_loop_c() -> str:
    """``omip_closed_loop_planar``'s generated text, built with libm's sin and cos and renamed
    ``closed_loop_libm`` (its own translation unit, so both builds sit in one harness)."""
    model = (CDIR / "omip_model.c").read_text()
    start = model.index("void omip_closed_loop_planar(")
    end = model.index("\n}\n", start) + 3
    text = model[start:end].replace("omip_closed_loop_planar", "closed_loop_libm")
    return f'#define OMIP_LIBM_TRIG\n#include "omip_internal.h"\n{text}'


def kernel_reference_c(raw_c: Path) -> str:
    """The reference's C, renamed ``cl_raw_kernel``, with sin and cos taken from the
    generated kernel instead of libm (to compare at equal trigonometry)."""
    text = raw_c.read_text().replace("cl_raw", "cl_raw_kernel")
    return f'#include "omip_internal.h"\n#define sin omip_sin\n#define cos omip_cos\n{text}'


def _run(cmd: list[str], **kw) -> str:
    return subprocess.run(cmd, check=True, capture_output=True, text=True, **kw).stdout


def _best(exe: Path, repeat: int = 3) -> list[float]:
    """Per-column minimum over ``repeat`` runs of a timing harness (a noisy, shared machine)."""
    runs = [[float(v) for v in _run([str(exe)]).split()] for _ in range(repeat)]
    return [min(col) for col in zip(*runs, strict=True)]


def _size_and_stack(d: Path, flags: list[str]) -> tuple[int, int, int]:
    """Code bytes and deepest stack chain at -Os of what the controller links: every function
    of ``omip_controller.c`` (it calls nothing of ``omip_model.c``)."""
    d.mkdir()
    text, stack = {}, {}
    for src, keep in (("omip_controller.c", None),):
        obj = d / f"{src}.o"
        _run(["gcc", "-std=c99", "-Os", *flags, "-fstack-usage", "-ffunction-sections", "-c",
              str(CDIR / src), "-o", str(obj)], cwd=d)
        for m in re.finditer(r"^\.text\.(\w+)\S*\s+(\d+)", _run(["size", "-A", str(obj)]),
                             re.M):
            if keep in (None, m.group(1)):
                text[m.group(1)] = int(m.group(2))
        for line in obj.with_suffix(".su").read_text().splitlines():
            name, size = line.split()[0].split(":")[-1], int(line.split()[1])
            if keep in (None, name):
                stack[name.split(".")[0]] = size
    # the trigonometry, if gcc keeps it out of line (called by plane_law): both, to be safe
    kernel = stack.get("omip_sincos", 0) + stack.get("omip_trig_poly", 0)
    entry = max(stack.get("omip_step", 0), stack.get("omip_period", 0))  # the firmware's call
    chain = entry + stack.get("step_core", 0) + max(stack.get("plane_law", 0),
                                                    stack.get("heading_wheels", 0)) + kernel
    return sum(text.values()), chain, len(text)


def main() -> int:
    """Run the measurements and print them."""
    with tempfile.TemporaryDirectory() as tmp:
        t = Path(tmp)
        (t / "bench.c").write_text(_with_values(HARNESS))
        exe = t / "bench"
        _run(["gcc", "-std=c99", "-O2", "-I", str(CDIR), str(t / "bench.c"),
              str(CDIR / "omip_model.c"), str(CDIR / "omip_controller.c"), "-lm",
              "-o", str(exe)])
        step_ns, bs_ns = _best(exe)
        print(f"omip_step: {step_ns:.1f} ns/call (target <= 80 ns); one plane's "
              f"omip_backstepping alone: {bs_ns:.1f} ns; ratio {step_ns / bs_ns:.2f}")

        (t / "cl.c").write_text(_with_values(CL_HARNESS))
        (t / "floor.c").write_text(FLOOR)
        (t / "libm.c").write_text(libm_closed_loop_c())
        raw_c = _harness_c(unsimplified_closed_loop(), t)
        (t / "raw_kernel.c").write_text(kernel_reference_c(raw_c))
        _run(["gcc", "-std=c99", "-O2", "-I", str(CDIR), str(t / "cl.c"),
              str(_harness_c(composed_closed_loop(), t)), str(raw_c), str(t / "raw_kernel.c"),
              str(t / "libm.c"), str(t / "floor.c"), str(CDIR / "omip_model.c"), "-lm",
              "-o", str(t / "cl")])
        joint, comp, raw, floor, trig, libm, raw_kernel = _best(t / "cl")
        print(f"closed-loop planar RHS, against CasADi's codegen of the unsimplified expressions "
              f"({raw:.1f} ns; target <= 0.6x):\n"
              f"  generated (jointly simplified, own sin/cos kernel) {joint:.1f} ns = "
              f"{joint / raw:.2f}x\n"
              f"  the same trigonometry on both sides: libm's (-DOMIP_LIBM_TRIG) {libm:.1f} ns = "
              f"{libm / raw:.2f}x; the kernel's (in the reference too, as separate sin and cos: "
              f"{raw_kernel:.1f} ns) "
              f"{joint / raw_kernel:.2f}x\n"
              f"  composition of the generated (tidied) functions {comp:.1f} ns = {comp / raw:.2f}x"
              f" (the joint function with libm: {libm / comp:.2f}x of it)\n"
              f"  libm floor (same I/O, one sincos and the three divisions only) {floor:.1f} ns = "
              f"{floor / raw:.2f}x; libm sincos alone {trig:.1f} ns = {trig / raw:.2f}x\n"
              f"  beyond that sincos: with libm {libm - trig:.1f} ns, unsimplified "
              f"{raw - trig:.1f} ns: {(libm - trig) / (raw - trig):.2f}x")

        for precision, flags, real in (("double", [], 8), ("single", ["-DOMIP_SINGLE"], 4)):
            code, chain, n_fun = _size_and_stack(t / precision, flags)
            structs = real * (10 + 6 + 6 + 7)  # params, state, reference, command
            print(f"controller at -Os ({precision}): {code} B of code in {n_fun} functions "
                  f"(target <= 4096 B); deepest stack {chain} B + structs {structs} B = "
                  f"{chain + structs} B (target <= 512 B)")

        t0 = time.perf_counter()
        _run([sys.executable, "-m", "derive", "generate", "--out", str(t / "gen")], cwd=ROOT)
        print(f"full regeneration: {time.perf_counter() - t0:.1f} s (target <= 20 s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
