"""Benchmarks of the generated C (issue 4 targets). Prints; asserts nothing.

Run: ``.venv/bin/python bench/bench_c.py``. Measures, in one run:

* ``omip_control_step`` (two planes, wheels, guard, projection): ns per call (target <= 80),
  side by side with one call of the generated ``omip_backstepping`` alone;
* controller code size at ``-Os`` (target <= 4 KiB) and its stack (``-fstack-usage``;
  target: work memory + stack <= 512 B);
* the planar closed-loop right-hand side (plant + adaptive controller): the generated, jointly
  simplified ``omip_closed_loop_planar`` against CasADi's code generation of the composition
  plant(controller(.)) of the generated functions (target: <= 0.6x);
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
static double now(void) { struct timespec ts; clock_gettime(CLOCK_MONOTONIC, &ts);
                          return ts.tv_sec + 1e-9 * ts.tv_nsec; }
int main(void) {
    const omip_params p = {0.5, 0.1, 9.81, 5.0, 5.0, 2.0, 0.05, 2.0, 1.2, 50.0};
    omip_reference r = {{0.0, 0.0, 0.0}, {0.0, 0.0, 0.0}};
    omip_state s = {0.2, 0.0, 0.1, 0.0, 0.3, 0.3};
    omip_command c;
    const long n = 5000000;
    volatile double sink = 0.0;
    double t0, t1, t2;
    long i;
    omip_real in[3], out[4], pb[6] = {0.5, 0.1, 9.81, 5.0, 5.0, 2.0};
    t0 = now();
    for (i = 0; i < n; ++i) {
        s.alpha = 0.2 + 1e-9 * (double)(i & 1023);
        omip_control_step(&p, &s, &r, 0.001, &c);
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
#include "omip.h"
int cl_composed(const double** arg, double** res, long long int* iw, double* w, int mem);
static double now(void) { struct timespec ts; clock_gettime(CLOCK_MONOTONIC, &ts);
                          return ts.tv_sec + 1e-9 * ts.tv_nsec; }
int main(void) {
    const long n = 5000000;
    double s[5] = {0.0, 0.2, 0.0, 0.0, 0.5}, r[3] = {0.0, 0.0, 0.0};
    const double p[7] = {0.5, 0.1, 0.3, 9.81, 5.0, 5.0, 2.0};
    double ds[5], out[3], w[400], F, xe, eb;
    long long int iw[10];
    const double *arg[3];
    double *res[4];
    volatile double sink = 0.0;
    double t0, t1, t2;
    long i;
    arg[0] = s; arg[1] = r; arg[2] = p;
    res[0] = ds; res[1] = &F; res[2] = &xe; res[3] = &eb;
    t0 = now();
    for (i = 0; i < n; ++i) {
        s[1] = 0.2 + 1e-9 * (double)(i & 1023);
        omip_closed_loop_planar(s, r, p, ds, out);
        sink += ds[3];
    }
    t1 = now();
    for (i = 0; i < n; ++i) {
        s[1] = 0.2 + 1e-9 * (double)(i & 1023);
        cl_composed(arg, res, iw, w, 0);
        sink += ds[3];
    }
    t2 = now();
    printf("%.2f %.2f\n", 1e9 * (t1 - t0) / n, 1e9 * (t2 - t1) / n);
    return sink == 12345.0;
}
"""


def composed_closed_loop_c(directory: Path) -> Path:
    """CasADi codegen of plant(controller(.)) from the generated functions, one plane."""
    import casadi as ca  # noqa: PLC0415

    from omip import artifacts  # noqa: PLC0415

    s, r, p = ca.SX.sym("s", 5), ca.SX.sym("r", 3), ca.SX.sym("p", 7)
    M, m, l, g, K1, K2, lam = (p[i] for i in range(7))
    F, lhat_dot, xe, eb = artifacts.function("backstepping")(
        ca.vertcat(s[1], s[3], s[4]), r, ca.vertcat(M, m, g, K1, K2, lam))
    ddq = artifacts.function("planar_dynamics")(s[0:2], s[2:4], F, ca.vertcat(M, m, l, g))
    fun = ca.Function("cl_composed", [s, r, p],
                      [ca.vertcat(s[2], s[3], ddq, lhat_dot), F, xe, eb])
    assert fun.sz_w() <= 400
    assert fun.sz_iw() <= 10
    gen = ca.CodeGenerator("cl_composed.c", {"with_header": False, "casadi_int": "long long int"})
    gen.add(fun)
    gen.generate(str(directory) + "/")
    return directory / "cl_composed.c"


def _run(cmd: list[str], **kw) -> str:
    return subprocess.run(cmd, check=True, capture_output=True, text=True, **kw).stdout


def _size_and_stack(d: Path, flags: list[str]) -> tuple[int, int, int]:
    """Code bytes of the controller's functions and the deepest stack chain at -Os."""
    d.mkdir()
    objs = []
    for src in ("omip_controller.c", "omip_model.c"):
        obj = d / f"{src}.o"
        _run(["gcc", "-std=c99", "-Os", *flags, "-fstack-usage", "-ffunction-sections", "-c",
              str(CDIR / src), "-o", str(obj)], cwd=d)
        objs.append(obj)
    sizes = _run(["size", "-A", *map(str, objs)])
    text = {m.group(1): int(m.group(2)) for m in
            re.finditer(r"^(\.text\.omip_\w+|\.text\.\w+)\s+(\d+)", sizes, re.M)}
    needed = [k for k in text if any(n in k for n in (
        "omip_control_step", "omip_backstepping", "omip_wheel_forces", "clamp",
        "finite3", "state_ok", "params_ok", "safe_command"))]
    stack = {}
    for su in d.glob("*.su"):
        for line in su.read_text().splitlines():
            parts = line.split()
            stack[parts[0].split(":")[-1]] = int(parts[1])
    chain = stack.get("omip_control_step", 0) + max(stack.get("omip_backstepping", 0),
                                                    stack.get("omip_wheel_forces", 0))
    return sum(text[k] for k in needed), chain, len(needed)


def main() -> int:
    """Run the measurements and print them."""
    with tempfile.TemporaryDirectory() as tmp:
        t = Path(tmp)
        (t / "bench.c").write_text(HARNESS)
        exe = t / "bench"
        _run(["gcc", "-std=c99", "-O2", "-I", str(CDIR), str(t / "bench.c"),
              str(CDIR / "omip_model.c"), str(CDIR / "omip_controller.c"), "-lm",
              "-o", str(exe)])
        step_ns, bs_ns = (float(v) for v in _run([str(exe)]).split())
        print(f"omip_control_step: {step_ns:.1f} ns/call (target <= 80 ns); one plane's "
              f"omip_backstepping alone: {bs_ns:.1f} ns; ratio {step_ns / bs_ns:.2f}")

        (t / "cl.c").write_text(CL_HARNESS)
        _run(["gcc", "-std=c99", "-O2", "-I", str(CDIR), str(t / "cl.c"),
              str(composed_closed_loop_c(t)), str(CDIR / "omip_model.c"), "-lm",
              "-o", str(t / "cl")])
        joint_ns, comp_ns = (float(v) for v in _run([str(t / "cl")]).split())
        print(f"closed-loop planar RHS: generated joint {joint_ns:.1f} ns, CasADi codegen of "
              f"the composition {comp_ns:.1f} ns: ratio {joint_ns / comp_ns:.2f} "
              f"(target <= 0.6)")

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
