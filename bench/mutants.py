"""Mutation harness: does the test suite notice a wrong sign, constant or operator?

Not a test. Each mutant is one textual change of one line in ``derive/``, ``omip/`` or the C
templates (a sign, a coefficient, a wheel angle, a gain, a projection bound, the integrator's
error control, a claim threshold, the noise seeding, the saturation, an emitted C operator,
a constant of the trig kernel). For each, a fresh copy of the working tree gets the change;
where it is in ``derive/`` the copy is regenerated first (``python -m derive generate``), so
the freshness test cannot be what catches it (a generator that refuses, exit 1, counts as
caught: by the gate). Then the relevant tests run in the copy with ``-x``; the first failing
test is the catcher.

Usage::

    .venv/bin/python bench/mutants.py            # all mutants, one line each, then the score
    .venv/bin/python bench/mutants.py --list     # names only
    .venv/bin/python bench/mutants.py NAME ...   # some of them

Survivors are either killed by a new test or listed in the README with the reason they are
harmless (equivalent mutants).
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PY = sys.executable

D = "tests/derive/"
PAPER = (D + "verify/test_paper_model.py", D + "verify/test_paper_control.py",
         D + "model/test_model_consistency.py", D + "control/test_backstepping.py")
VERDICTS = (D + "verify/test_verdicts_wrong_equations.py", D + "verify/test_paper_model.py",
            D + "verify/test_paper_control.py")
CODEGEN = (D + "codegen/test_casadi_functions.py", D + "control/test_closed_loop.py",
           D + "codegen/test_c_library.py", D + "codegen/test_c_hardening.py",
           D + "codegen/test_c_trig.py", D + "codegen/test_equivalence.py",
           D + "codegen/test_c_firmware.py", D + "codegen/test_firmware_equivalence.py",
           D + "codegen/test_controller_c.py")
RUNTIME = tuple(f"tests/omip/{name}.py" for name in (
    "model/test_loop", "model/test_layout", "model/test_controllers", "run/test_simulation",
    "run/test_driver", "run/test_metrics",
    "studies/test_claims", "studies/test_claims_constructed", "test_cli", "test_cli_inputs",
    "test_cli_edges", "test_differential", "run/test_experiment",
    "model/test_iosys", "core/test_params", "model/test_loop_heading"))
ROBOT = (D + "model/test_robot.py", D + "model/test_wheels_layout.py",
         D + "control/test_yaw.py", D + "model/test_motor.py")
FIRMWARE = (D + "codegen/test_firmware_equivalence.py", D + "codegen/test_c_firmware.py")
JIT = ("tests/omip/core/test_jit.py",)
TRUST = ("tests/omip/core/test_artifacts_trust.py", "tests/omip/core/test_artifacts.py")
GENERATE = ("tests/derive/test_generate_output.py", "tests/derive/test_generate_gate.py")
ROBUST = ("tests/omip/studies/test_robustness.py",)
STUDY = ("tests/omip/studies/test_comparison.py", "tests/omip/model/test_designs.py")
SWEEP = ("tests/omip/studies/test_sweeps.py", "tests/omip/studies/test_robustness.py")
ANIMATION = ("tests/omip/show/test_animation.py",)
SIMD = ("tests/omip/run/test_simd.py",)
NOISE = ("tests/omip/run/test_noise.py",)
FIXED = (D + "codegen/test_fixed_point.py", D + "codegen/test_on_target_fixed.py")
LAWS = (D + "codegen/test_firmware_equivalence.py", "tests/omip/model/test_firmware_laws.py",
        D + "codegen/test_on_target.py", D + "control/test_lqr.py")
FIXED_LAWS = (D + "codegen/test_fixed_point_laws.py", D + "codegen/test_on_target_fixed.py")
NMPC = ("tests/omip/model/test_nmpc.py", "tests/omip/model/test_paths.py",
        "tests/omip/run/test_sampled.py", "tests/omip/studies/test_tracking.py",
        "tests/omip/run/test_rti.py")
RTI = ("tests/omip/run/test_rti.py", "tests/omip/model/test_nmpc.py")
HEADING = ("tests/omip/run/test_sampled_symmetry.py",)


@dataclass(frozen=True)
class Mutant:
    """One change: ``old`` (exactly once in ``path``) becomes ``new``; ``tests`` judge it."""

    name: str
    path: str
    old: str
    new: str
    tests: tuple[str, ...]


M = Mutant
MUTANTS: tuple[Mutant, ...] = (
    # --- derive/: the model -------------------------------------------------------------
    M("rod-gravity-sign", "derive/model/rod.py", "R - mass * grav * E_Z", "R + mass * grav * E_Z",
      PAPER),
    M("rod-friction-sign", "derive/model/rod.py", "torque - friction * angle.diff(S.t)",
      "torque + friction * angle.diff(S.t)", PAPER),
    M("rod-inertia-coefficient", "derive/model/rod.py", "- inertia * angle.diff(S.t, 2)",
      "- 2 * inertia * angle.diff(S.t, 2)", PAPER),
    M("platform-friction-sign", "derive/model/platform.py", "force - reaction_h - friction",
      "force - reaction_h + friction", PAPER),
    M("planar-cog-cos", "derive/model/planar.py", "sp.cos(ang) * rod.E_Z", "sp.sin(ang) * rod.E_Z",
      PAPER),
    M("wheel-angle-rotated", "derive/model/wheels.py", "WHEEL_ANGLES = (sp.pi / 2,",
      "WHEEL_ANGLES = (sp.pi / 2 + sp.pi / 12,", PAPER),
    M("wheel-drive-direction", "derive/model/wheels.py",
      "return sp.Matrix([-sp.sin(phi), sp.cos(phi)])",
      "return sp.Matrix([sp.sin(phi), sp.cos(phi)])", PAPER),
    M("coupled-inertia", "derive/model/coupled.py", "S.I / 2 * (dd.T * dd)[0]",
      "S.I * (dd.T * dd)[0]", PAPER),
    M("coupled-platform-friction", "derive/model/coupled.py", "S.F_y - S.k * qd[1]",
      "S.F_y + S.k * qd[1]", PAPER),
    M("sensor-midpoint", "derive/model/sensor.py", "return -travel / 2 + slope * (v - v_min)",
      "return -travel / 3 + slope * (v - v_min)", PAPER),
    M("geometry-direction", "derive/model/geometry.py",
      "v = sp.Matrix([sp.sin(a) * sp.cos(b), sp.cos(a) * sp.sin(b), sp.cos(a) * sp.cos(b)])",
      "v = sp.Matrix([sp.sin(a) * sp.cos(b), sp.sin(a) * sp.sin(b), sp.cos(a) * sp.cos(b)])",
      PAPER),
    M("wheel-allocation-scale", "derive/model/wheels.py",
      "A = (B.T * gram.adjugate()).applyfunc(lambda e: tidy(tidy(e) / det))",
      "A = (B.T * gram.adjugate()).applyfunc(lambda e: tidy(2 * tidy(e) / det))", ROBOT),
    M("yaw-inertia-dropped", "derive/model/platform.py",
      "psi_ddot = sp.solve(sp.Eq(S.I_z * acc, S.N_z), acc)[0]",
      "psi_ddot = sp.solve(sp.Eq(acc, S.N_z), acc)[0]", ROBOT + RUNTIME),
    # --- derive/: the controller --------------------------------------------------------
    M("yaw-law-sign", "derive/control/yaw.py",
      "target = -S.yaw_wn**2 * (psi - S.psi_r) - 2 * S.yaw_zeta * S.yaw_wn * psidot",
      "target = S.yaw_wn**2 * (psi - S.psi_r) - 2 * S.yaw_zeta * S.yaw_wn * psidot", ROBOT),
    M("yaw-not-inverse", "derive/control/yaw.py",
      "inverse = platform.rotation(psi).T", "inverse = platform.rotation(psi)", ROBOT),
    M("virtual-control-gain", "derive/control/backstepping.py",
      "delta = sp.solve(sp.Eq(dV1_if_x2_is_d, -S.K1 * x_e**2), d)[0]",
      "delta = sp.solve(sp.Eq(dV1_if_x2_is_d, -2 * S.K1 * x_e**2), d)[0]", PAPER),
    M("control-law-K2", "derive/control/backstepping.py",
      "u_known = sp.solve(sp.Eq(dV2, -S.K1 * Xe**2 - S.K2 * Eb**2), U)[0]",
      "u_known = sp.solve(sp.Eq(dV2, -S.K1 * Xe**2 + S.K2 * Eb**2), U)[0]", PAPER),
    M("update-law-sign", "derive/control/backstepping.py",
      "dV3 = sp.expand(dV2_ad + lt * (-lhd) / (S.lam * S.l))",
      "dV3 = sp.expand(dV2_ad + lt * lhd / (S.lam * S.l))", PAPER),
    M("lyapunov-V3-weight", "derive/control/backstepping.py", "V3 = V2 + lt**2 / (2 * S.lam * S.l)",
      "V3 = V2 + lt**2 / (S.lam * S.l)", PAPER),
    # --- derive/: the verdict machinery -------------------------------------------------
    M("verdict-ratio-ignores-unknowns", "derive/verify/verdict.py",
      "    if chk.zero and not zero_check(c).zero:",
      "    if True:", VERDICTS),
    M("verdict-system-one-way", "derive/verify/verdict.py",
      'for src, dst in (("derived", "printed"), ("printed", "derived")):',
      'for src, dst in (("printed", "derived"),):', VERDICTS),
    M("zero-test-tolerance", "derive/symbolic/exact_zero.py", "ZERO_TOL = sp.Float(10) ** -35",
      "ZERO_TOL = sp.Float(10) ** 3", VERDICTS + PAPER),
    M("eq2-sign-unchecked", "derive/verify/checks_model.py",
      "if not same_sign(val, derived)), None)", "if False), None)", VERDICTS),
    M("eq7-plane-unchecked", "derive/verify/checks_model.py",
      '    for cmp, form in ((in_plane, "exact form at beta = 0"), (approx, "\'~=\' form")):',
      '    for cmp, form in ((approx, "\'~=\' form"),):', VERDICTS),
    # --- derive/: code generation -------------------------------------------------------
    M("c-inverse-sqrt", "derive/codegen/to_c.py", 'return f"(OMIP_R(1.0)/OMIP_SQRT(',
      'return f"(OMIP_R(2.0)/OMIP_SQRT(', CODEGEN),
    M("trig-pio2-tail", "derive/codegen/trig_kernel.py",
      "p3 = _round(mpmath.pi / 2 - p1 - p2, precision)",
      "p3 = _round(mpmath.pi / 2 - p1 - p2, precision) * 2", CODEGEN),
    M("trig-fit-degree", "derive/codegen/trig_kernel.py",
      "s, es = mpmath.chebyfit(_s, [0, q**2], ds + 1, error=True)",
      "s, es = mpmath.chebyfit(_s, [0, q**2], ds, error=True)", CODEGEN),
    M("trig-quadrant", "derive/codegen/templates/omip_internal.h.in",
      "case 1u: *s = cr; *c = -sr; break;", "case 1u: *s = cr; *c = sr; break;", CODEGEN),
    M("hoist-sign", "derive/codegen/controller_c.py",
      "            return -self._table[-e]", "            return self._table[-e]", CODEGEN),
    M("init-skips-check", "derive/codegen/templates/omip_controller.c.in",
      "    if (!params_ok(params)) {\n        return OMIP_FAULT_PARAMS;\n    }\n    {",
      "    if (0) {\n        return OMIP_FAULT_PARAMS;\n    }\n    {", CODEGEN),
    M("step-ignores-ready", "derive/codegen/templates/omip_controller.c.in",
      "    if (ctl->ready != OMIP_READY) {\n        safe_command(",
      "    if (0) {\n        safe_command(", CODEGEN),
    M("c-guard-saturation", "derive/codegen/templates/omip_controller.c.in",
      "if (worst > params->force_max) {", "if (worst > 2 * params->force_max) {", CODEGEN),
    M("c-guard-envelope", "derive/codegen/templates/omip_controller.c.in",
      "if (OMIP_FABS(state->alpha) > params->angle_limit",
      "if (OMIP_FABS(state->alpha) > 2 * params->angle_limit", CODEGEN),
    M("c-guard-lhat-clamp", "derive/codegen/templates/omip_controller.c.in",
      "cmd->lhat_x = omip_finite(s->lhat_x) ? clamp(s->lhat_x, p->l_min, p->l_max) : p->l_min;",
      "cmd->lhat_x = omip_finite(s->lhat_x) ? s->lhat_x : p->l_min;", CODEGEN),
    M("c-finite-bit-test", "derive/codegen/templates/omip_internal.h.in",
      "return (bits & UINT64_C(0x7ff0000000000000)) != UINT64_C(0x7ff0000000000000);",
      "return (bits & UINT64_C(0x7ff8000000000000)) != UINT64_C(0x7ff8000000000000);",
      CODEGEN),
    M("c-clamp-after-scaling", "derive/codegen/templates/omip_controller.c.in",
      "cmd->F_w[i] = clamp(cmd->F_w[i] * s, -params->force_max, params->force_max);",
      "cmd->F_w[i] *= s;", CODEGEN),
    M("c-projected-bit", "derive/codegen/templates/omip_controller.c.in",
      "status |= OMIP_FAULT_PROJECTED;", "status |= OMIP_OK;", CODEGEN),
    M("c-range-gravity", "derive/model/scenario.py", '"g": _r("0.1", "100", "m/s^2", "[]")',
      '"g": _r("0.1", "1e308", "m/s^2", "[]")', CODEGEN + RUNTIME),
    M("range-mass-open", "derive/model/scenario.py", '"M": _r("0.001", "1000", "kg", "[]")',
      '"M": _r("0.001", "1000", "kg", "(]")', CODEGEN + RUNTIME),
    M("range-duration", "derive/model/scenario.py", '"duration": _r("0.01", "3600", "s", "[]")',
      '"duration": _r("0", "3600", "s", "(]")', RUNTIME),
    # --- omip/: the runtime ---------------------------------------------------------------
    M("jit-record-unchecked", "omip/core/jit.py",
      "return record.read_text().strip() == _digest(target)", "return True", JIT),
    M("jit-group-writable", "omip/core/artifacts.py",
      "if st.st_mode & (stat.S_IWGRP | stat.S_IWOTH):", "if st.st_mode & stat.S_IWOTH:",
      (*JIT, "tests/omip/test_generated_robot.py")),
    M("jit-owner-unchecked", "omip/core/artifacts.py",
      'if hasattr(os, "getuid") and st.st_uid != os.getuid():', "if False:", JIT),
    M("manifest-digest-unchecked", "omip/core/artifacts.py",
      "if hashlib.sha256(data).hexdigest() != want:", "if False:", RUNTIME),
    M("file-digest-unchecked", "omip/core/artifacts.py",
      'if hashlib.sha256(data).hexdigest() != manifest()["files"].get(relative):', "if False:",
      RUNTIME + TRUST),
    M("cli-negative-numbers", "omip/cli.py", 'out.append(f"{argv[i]}={argv[i + 1]}")',
      "out.append(argv[i])", RUNTIME),
    M("claim-saturated-fraction", "omip/studies/claims.py", "SATURATED_FRACTION = 0.05",
      "SATURATED_FRACTION = 5.0", RUNTIME),
    M("projection-lower-bound", "omip/model/loop.py",
      'ca.logic_and(est <= P[layout["l_min"]], ld < 0)',
      'ca.logic_and(est <= P[layout["l_min"]], ld > 0)', RUNTIME + STUDY),
    M("projection-upper-bound", "omip/model/loop.py",
      'ca.logic_and(est >= P[layout["l_max"]], ld > 0)',
      'ca.logic_and(est >= 2 * P[layout["l_max"]], ld > 0)', RUNTIME + STUDY),
    M("saturation-bound", "omip/model/loop.py", "clipped = ca.fmin(ca.fmax(fw, -fmax), fmax)",
      "clipped = ca.fmin(ca.fmax(fw, -fmax), 2 * fmax)", RUNTIME + STUDY),
    M("saturation-off", "omip/model/loop.py", "return ca.if_else(sat > 0, clipped, fw), nz",
      "return ca.if_else(sat > 1, clipped, fw), nz", RUNTIME + STUDY),
    M("motor-back-emf-sign", "derive/model/motor.py",
      "voltage = S.R_a * current + S.K_t * w_m", "voltage = S.R_a * current - S.K_t * w_m",
      ROBOT),
    M("motor-gear-in-speed", "derive/model/motor.py", "w_m = S.N_g * s / S.r_w",
      "w_m = s / S.r_w", ROBOT),
    M("motor-limit-one-sided", "omip/model/loop.py", "limited = ca.fmin(ca.fmax(fw, at[0]), at[1])",
      "limited = ca.fmin(fw, at[1])", RUNTIME),
    M("motor-duty-clip", "derive/codegen/casadi_functions.py",
      "clipped = ca.fmin(ca.fmax(given, -1), 1)", "clipped = given", ROBOT + RUNTIME),
    M("motors-ignored", "omip/model/loop.py",
      'return ca.if_else(P[layout["motors"]] > 0, limited, fw) * P[layout["wheel_gain"]]',
      'return fw * P[layout["wheel_gain"]]', RUNTIME),
    M("firmware-saturation-moment", "omip/model/firmware.py", "force, nz = force * k, nz * k",
      "force, nz = force * k, nz", FIRMWARE),
    M("c-moment-not-scaled", "derive/codegen/templates/omip_controller.c.in",
      "        N_z *= s;\n", "", CODEGEN),
    M("outer-loop-damping", "omip/model/loop.py",
      "refddot = wn**2 * (cmd - ref) - 2 * zeta * wn * refdot",
      "refddot = wn**2 * (cmd - ref) + 2 * zeta * wn * refdot", RUNTIME + STUDY),
    M("lqr-feedback-sign", "omip/model/loop.py", "f = -(k_s * z[i[pos]] + k_angle * angles[k]",
      "f = -(-k_s * z[i[pos]] + k_angle * angles[k]", RUNTIME + STUDY),
    M("driver-start-status", "omip/run/driver.py", "w[2] = 2.0;", "w[2] = 0.0;", RUNTIME),
    M("driver-start-rate", "omip/run/driver.py", "res[0] = w + 3 + OMIP_NZ;", "res[0] = other;",
      RUNTIME),
    M("integrator-zero-rate", "omip/model/integrate.py",
      "k1 = ca.vertcat(*(ca.SX(0) if rate[j].is_zero() else k1[j] for j in range(n)))",
      "k1 = ca.vertcat(*(ca.SX(0) if rate[j].is_zero() else 0 * k1[j] for j in range(n)))",
      RUNTIME),
    M("driver-records-rejected", "omip/run/driver.py", "if (y[0] > 0.5) {", "if (y[0] > -0.5) {",
      RUNTIME),
    M("driver-ignores-events", "omip/run/driver.py",
      "if (cur[2] != 0.0 || end - cur[0] <= slack) break;",
      "if (end - cur[0] <= slack) break;", RUNTIME),
    M("driver-last-state-lost", "omip/run/driver.py",
      "if (cur != w) memcpy(w, cur, sizeof other);  /* the caller's w",
      "if (0) memcpy(w, cur, sizeof other);  /* the caller's w", RUNTIME),
    M("driver-returns-its-buffer", "omip/run/driver.py", "rec = buf[:kept].copy()",
      "rec = buf[:kept]", RUNTIME),
    M("driver-buffer-shared", "omip/run/driver.py", "self._local = threading.local()",
      "self._local = Run", RUNTIME),
    M("port-from-plant-first", "omip/model/loop.py", 'groups: tuple[str, ...] = ("model", "plant")',
      'groups: tuple[str, ...] = ("plant", "model")', RUNTIME + STUDY),
    M("layout-groups-swapped", "omip/model/layout.py",
      'return ParamLayout((("plant", artifacts.elements("omip_dynamics", "p")),',
      'return ParamLayout((("plant", artifacts.elements("omip_dynamics", "p")[::-1]),',
      RUNTIME + STUDY),
    M("prototype-scalar-by-pointer", "derive/codegen/c_library.py",
      'args.append(f"omip_real {port.name}" if size == 1',
      'args.append(f"omip_real *{port.name}" if size == 1', CODEGEN),
    M("heading-not-turned", "omip/model/loop.py",
      'body = ca.if_else(hold, artifacts.function("world_to_body")(force, psi), force)',
      "body = force", RUNTIME),
    M("wheel-gain-ignored", "omip/model/loop.py",
      'return ca.if_else(P[layout["motors"]] > 0, limited, fw) * P[layout["wheel_gain"]]',
      'return ca.if_else(P[layout["motors"]] > 0, limited, fw)', RUNTIME),
    M("yaw-moment-dropped", "omip/model/loop.py",
      'fw = artifacts.function("wheel_forces")(ca.vertcat(body, nz), L)',
      'fw = artifacts.function("wheel_forces")(ca.vertcat(body, 0), L)', RUNTIME),
    M("animation-trust-unchecked", "omip/show/animation.py",
      "    why = artifacts.untrusted(path, directory=False)", '    why = ""', ANIMATION),
    M("animation-nan-drawn", "omip/show/animation.py",
      "    if len(t) < 2 or not finite or np.any(np.diff(t) <= 0):",
      "    if len(t) < 2 or np.any(np.diff(t) <= 0):", ANIMATION),
    M("animation-frame-rate", "omip/show/animation.py",
      "    return run.t[0] + np.arange(n) / fps", "    return run.t[0] + np.arange(n) / (2 * fps)",
      ANIMATION),
    M("nmpc-wheel-bound-loose", "omip/model/nmpc.py", "self._lba, self._uba = -bound, bound",
      "self._lba, self._uba = -2 * bound, 2 * bound", NMPC),
    M("nmpc-terminal-cost-dropped", "omip/model/nmpc.py", "weight[n * width:, n * width:] = P",
      "weight[n * width:, n * width:] = 0 * P", NMPC),
    M("nmpc-gradient-sign", "omip/model/nmpc.py", "grad = 2 * self._weight @ (w - ref)",
      "grad = 2 * self._weight @ (ref - w)", NMPC),
    M("nmpc-angle-bound-ignored", "omip/model/nmpc.py",
      "lbx[idx], ubx[idx] = -bound - w[idx], bound - w[idx]", "pass", NMPC),
    M("nmpc-no-shift", "omip/model/nmpc.py",
      "self._guess = np.r_[self._guess[width:], self._guess[-_NX - _NU:]]",
      "self._guess = self._guess", NMPC),
    M("nmpc-jacobian-order", "omip/model/nmpc.py",
      "A = ca.sparsity_cast(ca.vec(J)[source.tolist()], sp)",
      "A = ca.sparsity_cast(ca.vec(J)[np.sort(source).tolist()], sp)", NMPC),
    M("rti-no-shift", "omip/run/rti.c",
      "        memmove(c->w, c->w + OMIP_WIDTH, sizeof(double) * (size - OMIP_WIDTH));", "", RTI),
    M("rti-force-bound-loose", "omip/run/rti.c", "ug[i] = c->fmax - row[OMIP_NX + i];",
      "ug[i] = 2 * c->fmax - row[OMIP_NX + i];", RTI),
    M("rti-beta-boxed-as-alpha", "omip/run/rti.c", "lo[1] = -c->bound - s[c->ib];",
      "lo[1] = -c->bound - s[c->ia];", RTI),
    M("rti-terminal-cost-dropped", "omip/run/rti.c", "PN[k] = 2.0 * P[k];", "PN[k] = 0.0 * P[k];",
      RTI),
    M("rti-qp-status-ignored", "omip/run/rti.c",
      "    if (c->qp_status != 0) return OMIP_RTI_QP;\n", "", RTI),
    M("rti-warm-up-once", "omip/run/rti.c", "iterations = c->warm_up;", "iterations = 1;", RTI),
    M("rti-measurements-unused", "omip/run/rti.c",
      "for (i = 0; i < 4; ++i) seen[meas[i]] = m[i];", "(void)meas;", RTI),
    M("rti-stage-lane-mixup", "omip/run/rti.c",
      "for (i = 0; i < OMIP_ROWS; ++i) row[i] = c->rout[i * OMIP_LANES + j];",
      "for (i = 0; i < OMIP_ROWS; ++i) row[i] = c->rout[i * OMIP_LANES];", RTI),
    M("rti-chain-rule-input-column", "omip/model/nmpc.py",
      "ca.horzcat(ca.MX(half, _NX), ju)", "ca.horzcat(ca.MX(half, _NX), 0 * ju)", RTI),
    M("rti-told-heading-zero", "omip/run/rti.c",
      "status = omip_rti_sample(c, seen, w[ipsi], nz,",
      "status = omip_rti_sample(c, seen, 0.0, nz,",
      (*HEADING, "tests/omip/run/test_rti.py")),
    M("nmpc-told-the-opposite-heading", "omip/run/sampled.py",
      "step = mpc(seen, psi, nz, t[k], reference)", "step = mpc(seen, -psi, nz, t[k], reference)",
      ("tests/omip/run/test_rti.py",)),
    M("heading-reference-ignored", "omip/model/loop.py",
      'ca.vertcat(psi, psidot), P[layout["psi_ref"]], yaw_p), 0)',
      "ca.vertcat(psi, psidot), 0, yaw_p), 0)", HEADING),
    M("nmpc-seen-rates-swapped", "omip/run/sampled.py", "seen[measured] = meas",
      "seen[measured] = meas[[2, 3, 0, 1]]", NMPC),
    M("lqr-feed-forward-dropped", "omip/run/experiment.py",
      'return force + ref("F_x", "F_y"), rates_c, errors', "return force, rates_c, errors", NMPC),
    M("path-lean-sign", "omip/model/paths.py", "rhs = np.hstack([a, np.zeros_like(a)])",
      "rhs = np.hstack([-a, np.zeros_like(a)])", NMPC),
    M("path-figure8-rate", "omip/model/paths.py",
      'self.size * (math.sqrt(2) if self.name == "figure8" else 1.0)', "self.size", NMPC),
    M("off-path-unchecked", "omip/run/sampled.py", "over = np.flatnonzero(err[:last + 1] > limit)",
      "over = np.flatnonzero(err[:last + 1] > 10 * limit)", NMPC),
    # --- derive/: the fixed-point period ----------------------------------------------------
    M("fixed-mul-units", "derive/codegen/fixed_point/arithmetic.py", "MUL_ULPS = 2\n",
      "MUL_ULPS = 1\n", FIXED),
    M("fixed-quadrant-sign", "derive/codegen/fixed_point/approximations.py",
      'f"case 1: {out_s} = {c.c}; {out_c} = -{s.c}; break;"',
      'f"case 1: {out_s} = -{c.c}; {out_c} = {s.c}; break;"', FIXED),
    M("fixed-one-newton-step", "derive/codegen/fixed_point/approximations.py",
      "    while r > NEWTON_TARGET:", "    while r > 1e-3:", FIXED),
    M("fixed-guard-open", "derive/codegen/fixed_point/emission.py",
      '    return "\\n        || ".join(guard)', '    return "\\n        && ".join(guard)',
      FIXED),
    M("fixed-product-bytes", "derive/codegen/templates/omip_fixed_runtime.c.in",
      "    return omip_q_upper(a, b, 3, 2u);", "    return omip_q_upper(a, b, 4, 2u);", FIXED),
    M("fixed-fast-centre", "derive/codegen/fixed_point/arithmetic.py", "MUL_FAST_CENTRE = 510\n",
      "MUL_FAST_CENTRE = 0\n", FIXED),
    M("fixed-fast-units", "derive/codegen/fixed_point/arithmetic.py", "MUL_FAST_ULPS = 511\n",
      "MUL_FAST_ULPS = 2\n", FIXED),
    M("fixed-avr-carry", "derive/codegen/fixed_point/emission.py",
      '["adc r27, r27"] if n == 0 else', '["add r27, r27"] if n == 0 else', FIXED),
    M("fixed-saturation-scale", "derive/codegen/fixed_point/period.py",
      '    fmax_q = bld.constant(pd.vals["force_max"])',
      '    fmax_q = bld.constant(pd.vals["force_max"] * Fraction(101, 100))', FIXED),
    M("fixed-lhat-step", "derive/codegen/fixed_point/period.py",
      '        total = bld.var(f"{lq} + {step.c}"', '        total = bld.var(f"{lq} - {step.c}"',
      FIXED),
    M("simd-fmin-swapped", "omip/run/simd.py", '"OP_FMIN": "SEL({a} < {b}, {a}, {b})"',
      '"OP_FMIN": "SEL({a} < {b}, {b}, {a})"', SIMD),
    M("simd-cos-quadrant", "omip/run/simd.py", "*c = SEL((q == 1.0) | (q == 2.0), -cc, cc);",
      "*c = SEL((q == 1.0) | (q == 3.0), -cc, cc);", SIMD),
    M("simd-noise-channel", "omip/run/simd.py", "e[L + j] = run[j] >= 0 ? noise[at + 1] : 0.0;",
      "e[L + j] = run[j] >= 0 ? noise[at] : 0.0;", SIMD),
    M("simd-lane-keeps-peak", "omip/run/simd.py", "    peak[j] = 0.0;\n}", "}", SIMD),
    M("simd-run-outlives-event", "omip/run/simd.py",
      "if (status == 0.0 && ++s[j] < samples) continue;",
      "if (++s[j] < samples) continue;", SIMD),
    M("batch-run-outlives-event", "omip/run/batch.py",
      "            if (status != 0.0) break;  /* the run ends at its first event */\n", "",
      SIMD),
    M("simd-contraction-allowed", "omip/run/simd.py",
      'return ("-ffp-contract=off", "-fno-trapping-math", *_SCHEDULE, *_FLAGS[lanes])',
      'return ("-ffp-contract=fast", "-mfma", "-fno-trapping-math", *_FLAGS[lanes])', SIMD),
    M("simd-alive-always", "omip/run/simd.py", "if (status == 0.0) ++alive[j];", "++alive[j];",
      SIMD),
    M("period-status-dropped", "derive/codegen/templates/omip_controller.c.in",
      "    return status | duty_status;\n}\n\nint omip_motor_duty(",
      "    return duty_status;\n}\n\nint omip_motor_duty(", CODEGEN),
    M("sweep-chunk-unchecked", "omip/studies/sweeps.py",
      'return cols if np.array_equal(cols["run"], np.arange(a, b)) else None', "return cols",
      SWEEP),
    M("sweep-columns-unchecked", "omip/studies/sweeps.py",
      'if meta.get("omip.sweep") != digest or meta.get("omip.chunk")',
      'if meta.get("omip.chunk")', SWEEP),
    M("artifacts-external-loaded", "omip/core/artifacts.py",
      '"loads code besides its expressions" if any(n in stream for n in _NOT_PLAIN)',
      '"loads code besides its expressions" if False', TRUST),
    M("artifacts-jit-loaded", "omip/core/artifacts.py", "or stream[marks[0] - 2] != 0 else",
      "or False else", TRUST),
    M("artifacts-file-owner-unchecked", "omip/core/artifacts.py",
      "problem = _untrusted_stat(os.fstat(handle.fileno()), directory=False)",
      'problem = ""', TRUST),
    M("artifacts-path-reopened", "omip/core/artifacts.py",
      'fun = ca.StringDeserializer(data.decode("ascii")).unpack()',
      "fun = ca.Function.load(str(path))", TRUST),
    M("c-init-constants-unchecked", "derive/codegen/templates/omip_controller.c.in",
      "            if (!omip_finite(ctl->k[n])) {", "            if (0) {",
      (D + "codegen/test_c_hardening.py",)),
    M("generate-stale-files-kept", "derive/generate.py", "            shutil.rmtree(old)\n",
      "            shutil.copytree(old / 'tree', output_dir, dirs_exist_ok=True)\n"
      "            shutil.rmtree(old)\n", GENERATE),
    M("generate-foreign-dir-written", "derive/generate.py",
      'if any(output_dir.iterdir()) and not (output_dir / "manifest.json").is_file():',
      "if False:", GENERATE),
    M("connect-no-deadline", "omip/studies/sweeps.py", "        worker.join(deadline)",
      "        worker.join(30 * deadline)", ("tests/omip/test_scheduler_addresses.py",)),
    M("sampled-segment-state-lost", "omip/run/sampled.py", "        w = W[:, -1]\n",
      "        w = args[0]\n", ("tests/omip/run/test_sampled.py",)),
    M("sweep-chunk-digest-unchecked", "omip/studies/sweeps.py",
      'if meta.get("omip.sha256") != _columns_digest(cols):', "if False:", SWEEP),
    M("sweep-chunk-of-another-controller", "omip/studies/sweeps.py",
      'or meta.get("omip.chunk") != _chunk_name(*job):', ":", SWEEP),
    M("sweep-grid-order", "omip/studies/sweeps.py", "x, y = xs[k // len(ys)], ys[k % len(ys)]",
      "x, y = xs[k % len(xs)], ys[k // len(xs)]", SWEEP),
    M("mc-chunk-noise-offset", "omip/run/montecarlo.py",
      "one = noise.runs(seed, a + lo, draws.noise_v[a + lo:a + hi], 2 * samples)",
      "one = noise.runs(seed, a, draws.noise_v[a + lo:a + hi], 2 * samples)", SWEEP),
    M("c-heading-sign", "derive/codegen/templates/omip_controller.c.in",
      "heading_wheels(ctl->k, F, sc, state->psi,", "heading_wheels(ctl->k, F, sc, -state->psi,",
      CODEGEN),
    M("integrator-error-scale", "omip/model/integrate.py",
      "scale = atol + rtol * ca.fmax(ca.fabs(z), ca.fabs(z5))",
      "scale = atol + 1e6 * rtol * ca.fmax(ca.fabs(z), ca.fabs(z5))", RUNTIME),
    M("integrator-step-growth", "omip/model/integrate.py",
      "grow = ca.fmin(5.0, ca.fmax(0.2, 0.9 * ca.power(ca.fmax(errn, 1e-10), -0.2)))",
      "grow = ca.fmin(5.0, ca.fmax(0.2, 0.9 * ca.power(ca.fmax(errn, 1e-10), -0.5)))", RUNTIME),
    M("settling-band", "omip/run/metrics.py", "outside = np.flatnonzero(np.abs(y) >= tol)",
      "outside = np.flatnonzero(np.abs(y) >= 10 * tol)", RUNTIME),
    M("settling-last-exit", "omip/run/metrics.py", "i = int(outside[-1])", "i = int(outside[0])",
      RUNTIME),
    M("settling-interpolation", "omip/run/metrics.py", "frac = (y0 - edge) / (y0 - y1)",
      "frac = (y0 - edge) / (y0 + y1)", RUNTIME),
    M("settling-edge-unsigned", "omip/run/metrics.py", "edge = math.copysign(tol, y0)",
      "edge = tol", RUNTIME),
    M("forces-claim-ignores-event", "omip/studies/claims.py",
      "None if late is None else late < 1e-3 and sim.event is None,",
      "None if late is None else late < 1e-3,", RUNTIME),
    M("claim-converge-by", "omip/studies/claims.py", "CONVERGE_BY = 5.0", "CONVERGE_BY = 1.0",
      RUNTIME),
    M("claim-lhat-target", "omip/studies/claims.py",
      "ok = abs(lx - 0.57) <= LHAT_TOL and abs(ly - 0.18) <= LHAT_TOL",
      "ok = abs(lx - 0.57) <= 10 * LHAT_TOL and abs(ly - 0.18) <= 10 * LHAT_TOL", RUNTIME),
    M("claim-experiment-bound", "omip/studies/claims.py",
      "max(devs.values()) <= 0.025", "max(devs.values()) <= 0.25", RUNTIME),
    M("claim-runaway-speed", "omip/studies/claims.py", "RUNAWAY_SPEED = 0.5",
      "RUNAWAY_SPEED = 50.0", RUNTIME),
    M("noise-seed-per-run", "omip/run/montecarlo.py",
      "return noise.runs(seed, k, np.array([noise_v]), 2 * samples).reshape(samples, 2).T",
      "return noise.runs(seed, 0, np.array([noise_v]), 2 * samples).reshape(samples, 2).T",
      STUDY + ROBUST),
    M("noise-c-run-index", "omip/run/noise.py",
      "uint64_t t = mix(mix(seed) + (uint64_t)(first + j)), s[4];",
      "uint64_t t = mix(mix(seed) + (uint64_t)(first)), s[4];", NOISE),
    M("noise-c-wedge", "omip/run/noise.py",
      "if (fs[i] + unit(s) * (fs[i + 1] - fs[i]) < density(x)) return sign * x;",
      "if (fs[i] + unit(s) * (fs[i + 1] - fs[i]) > density(x)) return sign * x;", NOISE),
    M("noise-c-tail", "omip/run/noise.py", "} while (b + b < a * a);", "} while (b < a * a);",
      NOISE),
    M("noise-layers-area", "omip/run/noise.py", "V = 4.92867323399e-3", "V = 4.9e-3", NOISE),
    M("noise-chunk-channels", "omip/run/montecarlo.py", "return one.reshape(-1, 2).T",
      "return one.reshape(2, -1)", STUDY + ROBUST + SWEEP),
    M("classes-settle-bound", "omip/run/montecarlo.py",
      'abs(finals[i["beta"]])) <= 0.05)', 'abs(finals[i["beta"]])) <= 0.5)', ROBUST),
    M("classes-nan-settles", "omip/run/montecarlo.py",
      '    unsettled = ~(np.maximum(abs(finals[i["alpha"]]), abs(finals[i["beta"]])) <= 0.05)',
      '    unsettled = np.maximum(abs(finals[i["alpha"]]), abs(finals[i["beta"]])) > 0.05',
      ROBUST),
    M("classes-codes-swapped", "omip/run/montecarlo.py",
      '_CODES = {1: "fall", 4: "guard trip",', '_CODES = {4: "fall", 1: "guard trip",', ROBUST),
    M("mc-hardware-delay-row", "omip/run/montecarlo.py",
      'H[HARDWARE_SIGNALS.index("delay")] = draws.delay[a:b]',
      'H[HARDWARE_SIGNALS.index("delay")] = draws.delay[:b - a]', STUDY),
    M("noise-amplitude", "omip/run/montecarlo.py", "rng.uniform(0.0, 2 * lsb, size=runs)",
      "rng.uniform(0.0, 20 * lsb, size=runs)", STUDY + ROBUST),
    M("mismatch-range", "omip/run/montecarlo.py", "rng.uniform(0.5, 1.5, size=(runs, 3))",
      "rng.uniform(0.9, 1.1, size=(runs, 3))", STUDY + ROBUST),
    M("params-range-closed", "omip/core/params.py", "low_open=not r[\"low_closed\"]",
      "low_open=False", RUNTIME),
    M("params-l-max-linked", "omip/core/params.py",
      'object.__setattr__(self, "l_max", check_named("l_max", self.l_max, l_min=self.l_min))',
      'object.__setattr__(self, "l_max", check_named("l_max", self.l_max, l_min=0.0))',
      RUNTIME),
    # --- the firmware's other laws (LQR, the outer loop) -----------------------------------
    M("c-lqr-rate-sign", "derive/codegen/templates/omip_controller.c.in",
      "p->lqr_k_v * v + p->lqr_k_rate * rate", "p->lqr_k_v * v - p->lqr_k_rate * rate", LAWS),
    M("c-outer-filter-euler", "derive/codegen/templates/omip_controller.c.in",
      "    next[1] = refdot + dt * r[2];", "    next[1] = refdot + dt * r[1];", LAWS),
    M("c-outer-adapts", "derive/codegen/templates/omip_controller.c.in",
      "params->l, r, &F[0], &unused);", "lx, r, &F[0], &unused);", LAWS),
    M("c-adaptive-reads-platform", "derive/codegen/templates/omip_controller.c.in",
      "    if (law != OMIP_LAW_ADAPTIVE\n", "    if (law != OMIP_LAW_OUTER\n", LAWS),
    M("lqr-bryson-force", "derive/control/lqr.py", "r = 1 / mpmath.mpf(bounds[\"force_max\"]) ** 2",
      "r = 1 / mpmath.mpf(bounds[\"force_max\"])", LAWS),
    M("fixed-outer-clip", "derive/codegen/fixed_point/period.py",
      "_clamp_c(raw.c, -lim, lim)", "_clamp_c(raw.c, -lim, 2 * lim)", FIXED_LAWS),
    M("fixed-lqr-velocity", "derive/codegen/templates/omip_fixed.c.in",
      '    velocity[0] = pl->xdot;\n    velocity[1] = pl->ydot;\n@LQR_PERIOD@',
      '    velocity[0] = pl->xdot;\n    velocity[1] = pl->xdot;\n@LQR_PERIOD@', FIXED_LAWS),
)


def _copy_tree(dest: Path) -> None:
    """The tracked and untracked-but-not-ignored files of the working tree, as they are."""
    names = subprocess.run(["git", "ls-files", "-z", "--cached", "--others",
                            "--exclude-standard"], cwd=ROOT, check=True,
                           capture_output=True).stdout.decode().split("\0")
    for name in filter(None, names):
        src = ROOT / name
        if src.is_file():
            (dest / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dest / name)


def _first_failure(output: str) -> str:
    found = re.search(r"^(?:FAILED|ERROR) (\S+)", output, re.MULTILINE)
    return found.group(1) if found else "?"


def run(mutant: Mutant, base: Path) -> tuple[str, str, float]:
    """``(outcome, catcher, seconds)``; outcome ``caught``, ``survived`` or ``error``."""
    start = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="omip-mutant-") as tmp:
        work = Path(tmp) / "tree"
        shutil.copytree(base, work)
        target = work / mutant.path
        text = target.read_text()
        if text.count(mutant.old) != 1:
            return "error", f"'{mutant.old[:40]}' occurs {text.count(mutant.old)} times", 0.0
        target.write_text(text.replace(mutant.old, mutant.new))
        # PYTHONPATH: subprocesses the tests start import the copy too, not an editable install
        env = {**os.environ, "PYTHONDONTWRITEBYTECODE": "1", "PYTHONPATH": str(work)}
        if mutant.path.startswith("derive/"):
            gen = subprocess.run([PY, "-m", "derive", "generate"], cwd=work, env=env,
                                 capture_output=True, text=True, check=False)
            if gen.returncode != 0:
                lines = gen.stderr.strip().splitlines() or ["?"]
                gated = all(ln.startswith("FAILED: ") for ln in lines)
                first = next((ln for ln in lines if ln.startswith("FAILED")), lines[-1])
                how = "generate gate" if gated else "generate crashed"
                return "caught", f"{how}: {first[:90]}", time.perf_counter() - start
        test = subprocess.run([PY, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider",
                               *mutant.tests], cwd=work, env=env, capture_output=True,
                              text=True, check=False)
        seconds = time.perf_counter() - start
        if test.returncode == 0:
            return "survived", "", seconds
        if test.returncode == 1:
            return "caught", _first_failure(test.stdout), seconds
        return "error", f"pytest exit {test.returncode}: {test.stdout[-200:]}", seconds


def main(argv: list[str] | None = None) -> int:
    """Run the mutants; print one line each and the score."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("names", nargs="*", help="run only these mutants")
    ap.add_argument("--list", action="store_true", help="list the mutants and exit")
    args = ap.parse_args(argv)
    by_name = {m.name: m for m in MUTANTS}
    if args.list:
        for m in MUTANTS:
            print(f"{m.name:32s} {m.path}")
        return 0
    unknown = [n for n in args.names if n not in by_name]
    if unknown:
        print(f"unknown mutant(s): {', '.join(unknown)}; see --list", file=sys.stderr)
        return 2
    chosen = [by_name[n] for n in args.names] or list(MUTANTS)
    counts = {"caught": 0, "survived": 0, "error": 0}
    with tempfile.TemporaryDirectory(prefix="omip-mutants-base-") as tmp:
        base = Path(tmp) / "tree"
        base.mkdir()
        _copy_tree(base)
        for m in chosen:
            outcome, catcher, seconds = run(m, base)
            counts[outcome] += 1
            print(f"{outcome:9s} {m.name:32s} {seconds:6.1f} s  {catcher}", flush=True)
    judged = counts["caught"] + counts["survived"]
    score = counts["caught"] / judged if judged else 0.0
    print(f"score: {counts['caught']} of {judged} caught ({score:.1%}); "
          f"{counts['survived']} survived, {counts['error']} harness errors")
    return 0


if __name__ == "__main__":
    sys.exit(main())
