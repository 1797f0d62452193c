"""Runtime parameters: Table 1-2 defaults from the manifest, and validation messages."""

from __future__ import annotations

import math

import pytest

from omip.core import artifacts
from omip.core.params import Initial, ParameterError, Params


def test_paper_parameters_come_from_the_manifest():
    p = Params.paper()
    table = artifacts.scenario()["parameters"]
    assert (p.M, p.m, p.l, p.L, p.g) == (table["M"]["value"], table["m"]["value"],
                                         table["l"]["value"], table["L"]["value"],
                                         table["g"]["value"])
    assert (p.lam, p.K1, p.K2) == (2.0, 5.0, 5.0)
    assert (p.I, p.c, p.k) == (0.0, 0.0, 0.0)  # assumption 3
    ini = Initial.paper()
    assert (ini.alpha0, ini.beta0) == (0.2, 0.1)  # Table 2
    assert ini.lhat0 == artifacts.scenario()["choices"]["lhat0"]["value"]


@pytest.mark.parametrize(("field", "value", "allowed"), [
    ("M", 0.0, "[0.001, 1000]"), ("m", -1.0, "[0.001, 1000]"), ("l", math.nan, "[0.001, 10]"),
    ("g", math.inf, "[0.1, 100]"), ("K1", 0.0, "(0, 10000]"), ("lam", -2.0, "(0, 10000]"),
    ("I", -1e-9, "[0, 100]"), ("c", math.nan, "[0, 10000]"),
    ("angle_limit", math.pi / 2, "(0, 1.5]"), ("l_max", 0.01, "[l_min = 0.05, 10]"),
])
def test_bad_parameter_names_itself_and_its_range(field, value, allowed):
    with pytest.raises(ParameterError) as err:
        Params.paper(**{field: value})
    assert str(err.value).startswith(f"{field} = ")
    assert allowed in str(err.value)


def test_unknown_and_non_numeric_parameters_are_refused():
    with pytest.raises(ParameterError, match="unknown parameter 'mass'"):
        Params.paper(mass=1.0)
    with pytest.raises(ParameterError, match="M = 'heavy' is not a number"):
        Params.paper(M="heavy")


@pytest.mark.parametrize(("field", "value"), [
    ("alpha0", math.pi / 2), ("alpha0", -math.pi / 2), ("beta0", 2.0), ("alpha0", math.nan),
    ("lhat0", 0.0), ("lhat0", -0.1), ("alphadot0", math.inf), ("x0", math.nan),
])
def test_bad_initial_state_is_refused(field, value):
    with pytest.raises(ParameterError, match=f"^{field} = "):
        Initial.paper(**{field: value})


def test_initial_vector_follows_the_manifest_order():
    ini = Initial.paper(alphadot0=0.3, x0=1.5, lhat0=0.4)
    vec = dict(zip(artifacts.state_order("closed_loop"), ini.vector(), strict=True))
    assert vec == {"x": 1.5, "y": 0.0, "alpha": 0.2, "beta": 0.1, "xdot": 0.0, "ydot": 0.0,
                   "alphadot": 0.3, "betadot": 0.0, "lhat_x": 0.4, "lhat_y": 0.4,
                   "ref_x": 0.0, "refdot_x": 0.0, "ref_y": 0.0, "refdot_y": 0.0, "psi": 0.0,
                   "psidot": 0.0}
