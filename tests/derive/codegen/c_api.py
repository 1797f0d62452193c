"""The C library's structs for ctypes, in one place for the C test modules."""

from __future__ import annotations

import ctypes

from derive.codegen.spec import PARAMS_FIELDS
from omip.core.artifacts import wheel_count


class Params(ctypes.Structure):
    """``omip_params`` (double precision), in the generator's field order."""

    _fields_ = [*((field, ctypes.c_double) for field, _, _ in PARAMS_FIELDS),
                ("law", ctypes.c_int)]


class State(ctypes.Structure):
    """``omip_state``."""

    _fields_ = [(n, ctypes.c_double) for n in
                ("alpha", "alphadot", "beta", "betadot", "lhat_x", "lhat_y", "psi", "psidot",
                 "x", "y", "xdot", "ydot", "ref_x", "refdot_x", "ref_y", "refdot_y")]


class Reference(ctypes.Structure):
    """``omip_reference``."""

    _fields_ = [("alpha_r", ctypes.c_double * 3), ("beta_r", ctypes.c_double * 3),
                ("psi_r", ctypes.c_double)]


class Command(ctypes.Structure):
    """``omip_command``."""

    _fields_ = [("F_x", ctypes.c_double), ("F_y", ctypes.c_double), ("N_z", ctypes.c_double),
                ("F_w", ctypes.c_double * wheel_count()), ("lhat_x", ctypes.c_double),
                ("lhat_y", ctypes.c_double), ("ref_x", ctypes.c_double),
                ("refdot_x", ctypes.c_double), ("ref_y", ctypes.c_double),
                ("refdot_y", ctypes.c_double)]


class Motion(ctypes.Structure):
    """``omip_motion``."""

    _fields_ = [(n, ctypes.c_double) for n in ("xdot", "ydot", "psi", "psidot")]


def control_step(lib: ctypes.CDLL, params: Params, state: State, dt: float = 0.01
                 ) -> tuple[int, Command]:
    """``omip_control_step`` with a zero reference: the status and the command."""
    cmd = Command()
    f = lib.omip_control_step
    f.restype = ctypes.c_int
    status = f(ctypes.byref(params), ctypes.byref(state), ctypes.byref(Reference()),
               ctypes.c_double(dt), ctypes.byref(cmd))
    return status, cmd
