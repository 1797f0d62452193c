"""The embedded C library: ``generated/c/omip.h``, ``omip_model.c``, ``omip_controller.c``.

Model functions are emitted from the same SymPy expressions as the CasADi functions
(``derive.codegen.spec``); the header and the controller come from the templates in
``derive/codegen/templates``. Every prototype comes from its function's ports
(:func:`prototype`), the same data as the manifest; all are ``omip_``-prefixed, with arrays
in the ports' order, e.g.::

    void omip_planar_dynamics(const omip_real q[2], const omip_real dq[2], omip_real F,
        const omip_real p[4], omip_real ddq[2]);
"""

from __future__ import annotations

import hashlib
import textwrap
from pathlib import Path

import sympy as sp

from derive.codegen import controller_c, trig_kernel
from derive.codegen import spec as SP
from derive.codegen.banner import banner
from derive.codegen.to_c import body
from derive.control import closed_loop, yaw
from derive.model import scenario as SC
from derive.model import symbols as S
from derive.model.robot import Robot

TEMPLATES = Path(__file__).resolve().parent / "templates"
WRITER = banner("derive/codegen/c_library.py")
"""The banner of the files this module writes itself (the others name their template)."""

PROTOTYPE_WIDTH = 90
"""Prototypes longer than this continue on an indented second line."""


def _names(symbols: tuple, array: str) -> dict:
    return {s: f"{array}[{i}]" for i, s in enumerate(symbols)}


def _c_arguments(spec: SP.Spec) -> tuple[str, list[str]]:
    """The C return type and parameters of ``spec``'s function, from its ports.

    Inputs come first in the ports' order: a scalar port by value, an array as
    ``const omip_real name[n]``. A single scalar output is the return value; otherwise
    array outputs keep their names and consecutive scalar outputs share one ``out[k]``.
    """
    args = []
    for port in spec.inputs:
        size = port.shape[0] * port.shape[1]
        args.append(f"omip_real {port.name}" if size == 1
                    else f"const omip_real {port.name}[{size}]")
    if len(spec.outputs) == 1 and spec.outputs[0].shape == (1, 1):
        return "omip_real", args
    scalars = 0
    for port in (*spec.outputs, None):
        size = 1 if port is None else port.shape[0] * port.shape[1]
        if port is not None and size == 1:
            scalars += 1
            continue
        if scalars:
            args.append(f"omip_real out[{scalars}]")
            scalars = 0
        if port is not None:
            args.append(f"omip_real {port.name}[{size}]")
    return "void", args


def output_names(spec: SP.Spec) -> dict[str, str]:
    """Where each scalar output of ``spec`` goes in C.

    Parameters
    ----------
    spec : Spec
        A generated function.

    Returns
    -------
    dict
        Scalar output name to ``""`` (the return value) or ``out[k]``.
    """
    if len(spec.outputs) == 1 and spec.outputs[0].shape == (1, 1):
        return {spec.outputs[0].name: ""}
    names, k = {}, 0
    for port in spec.outputs:
        if port.shape == (1, 1):
            names[port.name] = f"out[{k}]"
            k += 1
        else:
            k = 0  # the next run of scalars starts a new out[] (see _c_arguments)
    return names


def prototype(name: str, robot: Robot) -> str:
    """The C prototype of the generated function ``name`` (no semicolon), from its ports.

    Parameters
    ----------
    name : str
        A generated function.
    robot : Robot
        The robot generated for (the wheel ports' sizes).

    Returns
    -------
    str
        The prototype.
    """
    ret, args = _c_arguments(SP.spec(name, robot))
    lines = [f"{ret} {name if name.startswith('omip_') else 'omip_' + name}("]
    for k, arg in enumerate(args):
        piece = arg + (", " if k < len(args) - 1 else ")")
        if len(lines[-1]) + len(piece.rstrip()) > PROTOTYPE_WIDTH:
            lines[-1] = lines[-1].rstrip()
            lines.append("    ")
        lines[-1] += piece
    return "\n".join(lines)


def _planar(full: bool, robot: Robot) -> tuple[str, str]:
    accs, z = SP.planar_expressions(full)
    proto = prototype("planar_dynamics_full" if full else "planar_dynamics", robot)
    names = {**_names(z[:2], "q"), **_names(z[2:], "dq"), S.F_x: "F",
             **_names(SP.FULL_P if full else SP.PLANAR_P, "p")}
    return proto, body(accs, names, ["ddq[0]", "ddq[1]"])


_SOLVE4 = """\
/* Solve A x = b for a 4x4 A (row-major) by Gaussian elimination with partial pivoting. */
static void omip_solve4(omip_real A[16], omip_real b[4], omip_real x[4])
{
    int i, j, k, piv;
    for (k = 0; k < 4; ++k) {
        piv = k;
        for (i = k + 1; i < 4; ++i) {
            if (OMIP_FABS(A[4 * i + k]) > OMIP_FABS(A[4 * piv + k])) {
                piv = i;
            }
        }
        if (piv != k) {
            for (j = 0; j < 4; ++j) {
                const omip_real tmp = A[4 * k + j];
                A[4 * k + j] = A[4 * piv + j];
                A[4 * piv + j] = tmp;
            }
            {
                const omip_real tmp = b[k];
                b[k] = b[piv];
                b[piv] = tmp;
            }
        }
        for (i = k + 1; i < 4; ++i) {
            const omip_real f = A[4 * i + k] / A[4 * k + k];
            for (j = k; j < 4; ++j) {
                A[4 * i + j] -= f * A[4 * k + j];
            }
            b[i] -= f * b[k];
        }
    }
    for (i = 3; i >= 0; --i) {
        omip_real acc = b[i];
        for (j = i + 1; j < 4; ++j) {
            acc -= A[4 * i + j] * x[j];
        }
        x[i] = acc / A[4 * i + i];
    }
}
"""


def _omip(robot: Robot) -> tuple[str, str]:
    exprs, z = SP.omip_expressions()
    proto = prototype("omip_dynamics", robot)
    names = {**_names(z[:4], "q"), **_names(z[4:], "dq"), S.F_x: "F[0]", S.F_y: "F[1]",
             **_names(SP.FULL_P, "p")}
    outs = [f"A[{i}]" for i in range(16)] + [f"b[{i}]" for i in range(4)]
    code = ("    omip_real A[16], b[4];\n" + body(exprs, names, outs)
            + "\n    omip_solve4(A, b, ddq);")
    return proto, code


def _wheel_forces(robot: Robot) -> tuple[str, str]:
    alloc, _ = SP.wheel_expressions(robot)
    names = {S.F_bx: "F[0]", S.F_by: "F[1]", S.N_z: "F[2]", S.L: "L"}
    return prototype("wheel_forces", robot), body(list(alloc), names,
                                                  [f"F_w[{i}]" for i in range(len(alloc))])


def _platform_force(robot: Robot) -> tuple[str, str]:
    _, net = SP.wheel_expressions(robot)
    n = robot.layout().count
    names = {**_names(SP.wheel_symbols(n), "F_w"), S.L: "L"}
    return prototype("platform_force", robot), body(list(net), names,
                                                    [f"F[{i}]" for i in range(3)])


def _platform_motion(robot: Robot) -> tuple[str, str]:
    names = {S.F_bx: "F[0]", S.F_by: "F[1]", S.N_z: "F[2]", sp.Symbol("psi", real=True): "psi",
             S.I_z: "I_z"}
    outs = ["F_world[0]", "F_world[1]", "out[0]"]
    return prototype("platform_motion", robot), body(list(SP.motion_expressions()), names,
                                                     outs)


def _motor_names(robot: Robot) -> dict:
    me = SP.motor_expressions(robot)
    return {**dict(zip(me.motion, ("v[0]", "v[1]", "psi", "psidot"), strict=True)),
            **_names(SP.MOTOR_P, "p")}


_CLIP_DUTY = """    {{
        int i;
        out[0] = OMIP_R(0.0);
        for (i = 0; i < {n}; ++i) {{ /* the supply voltage bounds every duty cycle */
            if (duty[i] > OMIP_R(1.0) || duty[i] < OMIP_R(-1.0)) {{
                out[0] = OMIP_R(1.0);
                duty[i] = duty[i] > OMIP_R(0.0) ? OMIP_R(1.0) : OMIP_R(-1.0);
            }}
        }}
    }}"""


def _motor_command(robot: Robot) -> tuple[str, str]:
    me = SP.motor_expressions(robot)
    n = len(me.duty)
    names = {**_motor_names(robot), **_names(me.forces, "F_w")}
    code = body(list(me.duty), names, [f"duty[{i}]" for i in range(n)])
    return prototype("motor_command", robot), code + "\n" + _CLIP_DUTY.format(n=n)


def _motor_force(robot: Robot) -> tuple[str, str]:
    me = SP.motor_expressions(robot)
    n = len(me.force)
    clip = [f"d[{i}]" for i in range(n)]
    names = {**_motor_names(robot), **dict(zip(me.duties, clip, strict=True))}
    head = (f"    omip_real d[{n}];\n    int i;\n    for (i = 0; i < {n}; ++i) {{\n"
            "        d[i] = duty[i] > OMIP_R(1.0) ? OMIP_R(1.0)\n"
            "             : (duty[i] < OMIP_R(-1.0) ? OMIP_R(-1.0) : duty[i]);\n    }\n")
    return prototype("motor_force", robot), head + body(list(me.force), names,
                                                        [f"F_w[{i}]" for i in range(n)])


def _world_to_body(robot: Robot) -> tuple[str, str]:
    law = yaw.derive()
    names = {S.F_x: "F[0]", S.F_y: "F[1]", law.state[0]: "psi"}
    return prototype("world_to_body", robot), body(list(law.body_force), names,
                                                   ["F_b[0]", "F_b[1]"])


def _yaw_control(robot: Robot) -> tuple[str, str]:
    law = yaw.derive()
    names = {**_names(law.state, "s"), S.psi_r: "psi_r", **_names(SP.YAW_P, "p")}
    code = "    omip_real N_z;\n" + body([law.moment], names, ["N_z"]) + "\n    return N_z;"
    return prototype("yaw_control", robot), code


def _backstepping(robot: Robot) -> tuple[str, str]:
    st = closed_loop.staged_controller()  # = SP.backstepping_expressions(), in stages
    proto = prototype("backstepping", robot)
    names = {**_names(st.state, "s"), **_names(st.reference, "r"), **_names(SP.CONTROL_P, "p")}
    return proto, body(list(st.outputs), names, [f"out[{i}]" for i in range(4)],
                       definitions=st.definitions)


def _closed_loop(robot: Robot) -> tuple[str, str]:
    st = closed_loop.staged_closed_loop()
    proto = prototype("closed_loop_planar", robot)
    names = {**_names(st.state, "s"), **_names(st.reference, "r"),
             **_names(SP.CLOSED_LOOP_P, "p")}
    return proto, body(list(st.outputs), names, [*(f"ds[{i}]" for i in range(5)),
                                                 *(f"out[{i}]" for i in range(3))],
                       definitions=st.definitions)


def _sensor(robot: Robot) -> tuple[str, str]:
    proto = prototype("sensor_angle", robot)
    code = ("    omip_real angle;\n" + body([SP.sensor_expression(robot)],
                                           {S.V_pot: "V", S.V_min: "V_min", S.V_max: "V_max"},
                                           ["angle"]) + "\n    return angle;")
    return proto, code


def _frictions() -> str:
    """The header's note on the model parameters I, c, k (from the symbol table)."""
    extra = SP.FULL_P[len(SP.PLANAR_P):]
    span = f"p[{SP.FULL_P.index(extra[0])}..{SP.FULL_P.index(extra[-1])}]"
    lines = [f"/* Model parameters of omip_planar_dynamics_full and omip_dynamics ({span}):"]
    for sym in extra:
        info = S.describe(sym)
        text = textwrap.wrap(f"{info.name} [{info.unit}]: {info.description}", 88)
        lines += [f" *   {text[0]}", *(f" *     {more}" for more in text[1:])]
    return "\n".join([*lines, " * All are zero in the paper's model (assumption 3). */"])


def _c_bound(value: str) -> str:
    return f"p->{value}" if value.isidentifier() else f"OMIP_R({float(value)!r})"


def _params_struct() -> str:
    lines = ["typedef struct {"]
    for field, key, meaning in SP.PARAMS_FIELDS:
        rng = SC.RANGES[key]
        lines.append(f"    omip_real {field + ';':<13} /* {meaning} [{rng.unit}], in "
                     f"{rng.text()} */")
    lines.append(f"    int law;                /* the controller: {', '.join(SP.LAWS)} */")
    return "\n".join([*lines, "} omip_params;"])


def _params_ok() -> str:
    tests = []
    for field, key, _ in SP.PARAMS_FIELDS:
        rng = SC.RANGES[key]
        lo, hi = _c_bound(rng.low), _c_bound(rng.high)
        closed = int(rng.low_closed) + 2 * int(rng.high_closed)
        tests.append(f"in_range(p->{field}, {lo}, {hi}, {closed})")
    tests.append(f"p->law >= 0 && p->law <= {len(SP.LAWS) - 1}")
    return "    return " + "\n           && ".join(tests) + ";"


def _defaults_macro(robot: Robot) -> str:
    items = [*(f"OMIP_R({v!r})" for v in SP.defaults(robot).values()), SP.LAWS[0]]
    lines, line = [], "{"
    for k, item in enumerate(items):
        piece = item + (", " if k < len(items) - 1 else "}")
        if len(line) + len(piece) > 80:
            lines.append(line.rstrip() + " \\")
            line = "    "
        line += piece
    return "\n".join([*lines, line])


def _model_header(robot: Robot, protos: list[str]) -> str:
    """``omip_model.h``: every model function with each port documented from its data."""
    out = [f"/* {WRITER} */",
           ("/* The generated model functions (the same expressions as the CasADi functions "
            "of generated/casadi)."), " * Every array is in its port's order; units in [ ]. */",
           "#ifndef OMIP_MODEL_H", "#define OMIP_MODEL_H", "", '#include "omip.h"', "",
           "#ifdef __cplusplus", 'extern "C" {', "#endif", "", _frictions(), ""]
    for spec, proto in zip((s for s in SP.specs(robot) if s.name in _C_FUNCTIONS), protos,
                           strict=True):
        doc = [f"/* {piece}" if k == 0 else f" * {piece}"
               for k, piece in enumerate(textwrap.wrap(spec.doc + ".", 86))]
        c_names = output_names(spec)
        for kind, ports in (("in", spec.inputs), ("out", spec.outputs)):
            for port in ports:
                size = port.shape[0] * port.shape[1]
                name = port.name if size == 1 else f"{port.name}[{size}]"
                label = kind
                if kind == "out" and port.name in c_names:
                    label = "returns" if c_names[port.name] == "" else "out"
                    name = f"{c_names[port.name]} = {port.name}" if c_names[port.name] else name
                units = ", ".join(u or "-" for u in port.units)
                what = (", ".join(f"{e} [{u or '-'}]" for e, u in
                                  zip(port.elements, port.units, strict=True))
                        if port.elements else port.meaning)
                text = f"{label} {name}: {what}" + ("" if port.elements or not units
                                                  else f" [{units}]")
                for k, piece in enumerate(textwrap.wrap(text, 84)):
                    doc.append(f" *   {piece}" if k == 0 else f" *       {piece}")
        out += [*doc[:-1], doc[-1] + " */", f"{proto};", ""]
    out += ["#ifdef __cplusplus", "}", "#endif", "", "#endif /* OMIP_MODEL_H */", ""]
    return "\n".join(out)


_C_FUNCTIONS = ("planar_dynamics", "planar_dynamics_full", "omip_dynamics", "wheel_forces",
                "platform_force", "platform_motion", "motor_command", "motor_force",
                "world_to_body", "yaw_control", "backstepping", "closed_loop_planar",
                "sensor_angle")
"""The model functions the C library has, in the manifest's order of their specs."""


def _simulator(robot: Robot) -> str:
    tab = robot.symbol_values()
    plant = ", ".join(str(float(tab[s])) for s in SP.FULL_P)
    yaw_p = [str(float(robot.value(k))) for k in ("platform.L", "platform.I_z",
                                                  "control.yaw_wn", "control.yaw_zeta")]
    text = (TEMPLATES / "omip_sim.c.in").read_text()
    for key, val in {"@BANNER@": banner("derive/codegen/templates/omip_sim.c.in"),
                     "@PLANT_P@": plant,
                     "@L@": yaw_p[0], "@I_Z@": yaw_p[1],
                     "@ALPHA0@": SC.TABLE2["alpha0"], "@BETA0@": SC.TABLE2["beta0"],
                     "@LHAT0@": SC.CHOICES["lhat0"][0]}.items():
        text = text.replace(key, val)
    return text


# The C contract: every generated file compiles warning-free under these (the Makefile and
# the tests use them).
STRICT_CFLAGS = ("-std=c99", "-pedantic", "-Wall", "-Wextra", "-Werror")

_MAKEFILE = f"""# {banner("derive/codegen/c_library.py")}
CC ?= gcc
AR ?= ar
CFLAGS ?= {" ".join(STRICT_CFLAGS)} -O2
LIB = omip_model.c omip_controller.c@FIXED_C@
HEADERS = omip.h omip_model.h omip_internal.h@FIXED_H@

lib: libomip.a

libomip.a: $(LIB:.c=.o)
	$(AR) rcs $@ $^

%.o: %.c $(HEADERS)
	$(CC) $(CFLAGS) -c -o $@ $<

check: omip_check
	./omip_check

omip_check: omip_check.c libomip.a $(HEADERS)
	$(CC) $(CFLAGS) -o $@ omip_check.c libomip.a -lm

sim: omip_sim

omip_sim: omip_sim.c libomip.a $(HEADERS)
	$(CC) $(CFLAGS) -o $@ omip_sim.c libomip.a -lm

run: omip_sim
	./omip_sim omip_sim.csv

clean:
	rm -f omip_sim omip_sim.csv omip_check libomip.a *.o

.PHONY: lib check sim run clean
"""


def makefile(fixed_point: bool = True) -> str:
    """The tree's ``c/Makefile``: the library with the fixed-point controller or without.

    Parameters
    ----------
    fixed_point : bool, optional
        Whether the tree has ``omip_fixed.c`` (:mod:`derive.codegen.fixed_point`).

    Returns
    -------
    str
        The Makefile.
    """
    return (_MAKEFILE.replace("@FIXED_C@", " omip_fixed.c" if fixed_point else "")
            .replace("@FIXED_H@", " omip_fixed.h" if fixed_point else ""))


def render(robot: Robot, version: str, fixed_point: bool = True) -> dict[str, bytes]:
    """The C library: public header, model header, internal header, sources, Makefile.

    ``c/omip.h`` has the API only, ``c/omip_model.h`` the model functions (every port
    documented), ``c/omip_internal.h`` the trig kernel and libm aliases; then the sources, the
    simulator and the Makefile.

    Parameters
    ----------
    robot : Robot
        The robot generated for (its wheels and its defaults).
    version : str
        The generator's version (``OMIP_VERSION``).
    fixed_point : bool, optional
        Whether the tree has the fixed-point controller (its Makefile builds it).

    Returns
    -------
    dict
        Path (relative to ``generated/``) to bytes.
    """
    parts = [_planar(False, robot), _planar(True, robot), _omip(robot), _wheel_forces(robot),
             _platform_force(robot), _platform_motion(robot), _motor_command(robot),
             _motor_force(robot), _world_to_body(robot),
             _yaw_control(robot), _backstepping(robot), _closed_loop(robot), _sensor(robot)]
    n = robot.layout().count
    deg = ", ".join(sp.sstr(a) for a in robot.angles_deg)
    model = [f"/* {WRITER} */", '#include "omip_internal.h"', "", _SOLVE4]
    for proto, code in parts:
        model += [proto, "{", code, "}", ""]
    model_c = "\n".join(model)
    header = (TEMPLATES / "omip.h.in").read_text()
    for key, val in {"@BANNER@": banner("derive/codegen/templates/omip.h.in"),
                     "@ROBOT_LINE@": f"{robot.name}, {n} wheels at {deg} deg",
                     "@ROBOT@": robot.name, "@N_WHEELS@": str(n), "@VERSION@": version,
                     "@MODEL_SHA256@": hashlib.sha256(model_c.encode()).hexdigest(),
                     "@PARAMS_STRUCT@": _params_struct(),
                     "@DEFAULTS@": _defaults_macro(robot)}.items():
        header = header.replace(key, val)
    internal = (TEMPLATES / "omip_internal.h.in").read_text().replace(
        "@BANNER@", banner("derive/codegen/templates/omip_internal.h.in"))
    internal = internal.replace("@TRIG_KERNEL@", trig_kernel.c_source())
    pieces = controller_c.render(robot)
    header = header.replace("@N_K@", pieces["@N_K@"])
    controller = (TEMPLATES / "omip_controller.c.in").read_text().replace(
        "@BANNER@", banner("derive/codegen/templates/omip_controller.c.in"))
    for key, val in {**pieces, "@PARAMS_OK@": _params_ok()}.items():
        controller = controller.replace(key, val)
    return {"c/omip.h": header.encode(),
            "c/omip_model.h": _model_header(robot, [p for p, _ in parts]).encode(),
            "c/omip_internal.h": internal.encode(), "c/omip_model.c": model_c.encode(),
            "c/omip_controller.c": controller.encode(),
            "c/omip_sim.c": _simulator(robot).encode(),
            "c/Makefile": makefile(fixed_point).encode()}
