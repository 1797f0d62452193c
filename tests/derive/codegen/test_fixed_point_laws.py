"""The fixed point's other controllers against the double ``omip_period`` with the same law:
``omip_q_lqr_period`` (``OMIP_LAW_LQR``) and ``omip_q_outer_period`` (``OMIP_LAW_OUTER``, its
filter's next state too). Every output within its derived bound over the whole envelope, the
guard exact at the envelope's edge (the largest integer inside passes, the next one out is
refused), the status the double's but at the saturation threshold."""

from __future__ import annotations

import ctypes
import json

import numpy as np
import pytest

from derive.codegen.spec import LAWS, defaults
from tests.derive.codegen.c_api import Params, Reference, State
from tests.derive.codegen.test_fixed_point import QReference, QState, _command, _lib, tree_of

ENVELOPE, SATURATED, NULL = 2, 4, 16
FILTER = ("ref_x", "refdot_x", "ref_y", "refdot_y")


class QPlatform(ctypes.Structure):
    _fields_ = [(n, ctypes.c_int32) for n in ("x", "y", "xdot", "ydot")]


class QFilter(ctypes.Structure):
    _fields_ = [(n, ctypes.c_int32) for n in FILTER]


class LawRunner:
    """A fixed-point law of a tree and the double one on the same inputs."""

    def __init__(self, lib, meta: dict, params: dict, law: str) -> None:
        self.lib, self.law, self.meta = lib, law, meta[law]
        self.n = sum(1 for k in self.meta["outputs"] if k.startswith("F_w"))
        self.qcmd, self.cmd = (_command(ctypes.c_int32, self.n),
                               _command(ctypes.c_double, self.n))
        self.ctl = ctypes.create_string_buffer(4096)
        self.lib.omip_period.restype = ctypes.c_int
        code = LAWS.index(f"OMIP_LAW_{law.upper()}")
        assert lib.omip_init(ctypes.byref(Params(**params, law=code)), self.ctl) == 0

    def quantize(self, values: dict) -> dict:
        return {k: round(v * 2.0 ** self.meta["inputs"][k]["frac"]) for k, v in values.items()}

    def fixed(self, q: dict):
        s = QState(**{k: q.get(k, 0) for k, _ in QState._fields_})
        pl = QPlatform(*(q[k] for k, _ in QPlatform._fields_))
        r = QReference(psi_r=q["psi_r"])
        cmd, duty = self.qcmd(), (ctypes.c_int32 * self.n)()
        if self.law == "lqr":
            status = self.lib.omip_q_lqr_period(ctypes.byref(s), ctypes.byref(pl),
                                                ctypes.byref(r), ctypes.byref(cmd), duty)
            nxt = None
        else:
            f, nxt = QFilter(*(q[k] for k in FILTER)), QFilter()
            status = self.lib.omip_q_outer_period(ctypes.byref(s), ctypes.byref(pl),
                                                  ctypes.byref(f), ctypes.byref(r),
                                                  ctypes.c_int32(q["dt"]), ctypes.byref(cmd),
                                                  duty, ctypes.byref(nxt))
        outs = self._outputs(cmd, duty, nxt)
        return status, {k: v / 2.0 ** self.meta["outputs"][k]["frac"] for k, v in outs.items()}

    def exact(self, q: dict):
        x = {k: v / 2.0 ** self.meta["inputs"][k]["frac"] for k, v in q.items()}
        s = State(**{k: x[k] for k, _ in State._fields_ if k in x}, lhat_x=0.3, lhat_y=0.3)
        r = Reference(psi_r=x["psi_r"])
        v = (ctypes.c_double * 2)(x["xdot"], x["ydot"])
        cmd, duty = self.cmd(), (ctypes.c_double * self.n)()
        status = self.lib.omip_period(self.ctl, ctypes.byref(s), ctypes.byref(r), v,
                                      ctypes.c_double(x.get("dt", 0.01)), ctypes.byref(cmd),
                                      duty)
        return status, self._outputs(cmd, duty, None if self.law == "lqr" else cmd)

    def _outputs(self, cmd, duty, nxt) -> dict:
        out = {"F_x": cmd.F_x, "F_y": cmd.F_y, "N_z": cmd.N_z}
        out.update({f"F_w[{i}]": cmd.F_w[i] for i in range(self.n)})
        out.update({f"duty[{i}]": duty[i] for i in range(self.n)})
        if nxt is not None:
            out.update({f"next.{k}": getattr(nxt, k) for k in FILTER})
        return out


LAW_TREES = ("paper", "five-wheel")
"""The paper's tree and the five-wheel robot's (irregular wheels, its own motors and
potentiometers)."""


@pytest.fixture(scope="module", params=[
    pytest.param((t, law), id=f"{t}-{law}", marks=() if t == "paper" else pytest.mark.slow)
    for t in LAW_TREES for law in ("lqr", "outer")])
def runner(request, root, tmp_path_factory):
    tree, law = request.param
    cdir, robot = tree_of(request, root, tree)
    meta = json.loads((cdir / "omip_fixed.json").read_text())
    params = defaults(robot)
    lib = _lib(cdir, tmp_path_factory.mktemp(f"{tree}-{law}"))
    return LawRunner(lib, meta, params, law), params


def _inputs(meta: dict, rng, n: int) -> list[dict]:
    """Uniform over the envelope, a third at a tenth of it, some rows at its very edges."""
    rows = []
    for k in range(n):
        scale = (1.0, 0.1, 0.01)[k % 3]
        row = {}
        for name, spec in meta["inputs"].items():
            lo, hi = spec["low"], spec["high"]
            if name == "dt":
                row[name] = rng.uniform(lo, hi)
            elif k % 17 == 0:
                row[name] = rng.choice([lo, hi]) * (1 - 2.0**-20)
            else:
                row[name] = rng.uniform(lo, hi) * scale
        rows.append(row)
    return rows


@pytest.fixture(scope="module")
def compared(runner):
    run, params = runner
    rng = np.random.default_rng(20261221)
    worst = dict.fromkeys(run.meta["outputs"], 0.0)
    statuses = []
    for x in _inputs(run.meta, rng, 4000):
        q = run.quantize(x)
        (sf, fo), (sd, do) = run.fixed(q), run.exact(q)
        statuses.append((sf, sd, do))
        for k in worst:
            worst[k] = max(worst[k], abs(fo[k] - do[k]))
    return worst, statuses, run, params["force_max"]


def test_every_output_is_within_its_derived_bound(compared):
    worst, _, run, _ = compared
    for name, spec in run.meta["outputs"].items():
        assert worst[name] <= spec["bound"], (name, worst[name], spec["bound"])
        assert worst[name] > 0, name  # not vacuous: the fixed point is not the double
        assert spec["bound"] < 1e4 * worst[name], (name, worst[name], spec["bound"])


def test_the_status_is_the_doubles_but_at_a_threshold(compared):
    _, statuses, run, fmax = compared
    flips = 0
    for sf, sd, do in statuses:
        assert sf & ENVELOPE == sd & ENVELOPE
        if sf != sd:
            assert (sf ^ sd) & ~SATURATED == 0, (sf, sd)
            assert (any(abs(abs(do[f"F_w[{i}]"]) - fmax) < 1e-2 for i in range(run.n))
                    or any(abs(abs(do[f"duty[{i}]"]) - 1) < 1e-3 for i in range(run.n)))
            flips += 1
    assert flips <= len(statuses) // 100
    assert sum(1 for sf, _, _ in statuses if sf & SATURATED) > 100  # both branches run
    assert sum(1 for sf, _, _ in statuses if sf == 0) > 100


def test_the_guard_is_exact_at_the_envelopes_edge(runner):
    """An off-by-one at the edge would let through a value the bounds do not cover."""
    run, _ = runner
    base = run.quantize(dict.fromkeys(run.meta["inputs"], 0.0))
    for name, spec in run.meta["inputs"].items():
        for bound, step in ((spec["low"], -1), (spec["high"], 1)):
            edge = int(np.floor(abs(bound) * 2.0 ** spec["frac"])) * (1 if step > 0 else -1)
            status, _ = run.fixed({**base, name: edge})
            assert not status & ENVELOPE, (name, edge)
            status, out = run.fixed({**base, name: edge + step})
            assert status == ENVELOPE, (name, edge + step)
            assert all(v == 0 for v in out.values()), name


def test_null_pointers_are_refused(runner):
    run, _ = runner
    fn = run.lib.omip_q_lqr_period if run.law == "lqr" else run.lib.omip_q_outer_period
    assert fn(*([None] * (5 if run.law == "lqr" else 8))) == NULL
