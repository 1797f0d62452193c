"""The paper's scenario (Tables 1-2) and this project's documented choices.

One source for the numbers the generated simulator, the manifest and the runtime use. The
paper's values are data; what the paper leaves open (``l^(0)``, the controller's envelope
limits) is marked as a choice so the reports can say so.
"""

from __future__ import annotations

import sympy as sp

from derive import symbols as S

TABLE1_ORDER = (S.M, S.m, S.l, S.L, S.g, S.lam, S.K1, S.K2)
"""Table 1's symbols in the order the manifest lists them."""

TABLE2 = {"alpha0": "0.2", "beta0": "0.1", "x0": "0", "y0": "0", "alpha_r": "0",
          "beta_r": "0"}
"""Table 2: initial values and references (rad, m)."""

CHOICES = {
    "lhat0": ("0.5", "m", "initial estimate l^(0); not given by the paper"),
    "duration": ("20", "s", "simulated time of Figs. 11-16"),
    "l_min": ("0.05", "m", "lower bound of the l^ projection"),
    "l_max": ("2.0", "m", "upper bound of the l^ projection"),
    "angle_limit": ("1.2", "rad", "envelope guard on |alpha|, |beta| (below pi/2)"),
    "force_max": ("50.0", "N", "envelope guard and saturation of a wheel force"),
}
"""Values the paper does not give: (value, unit, meaning)."""


def manifest_entry() -> dict:
    """The scenario as JSON data for ``generated/manifest.json``."""
    tab = S.table1()
    params = {}
    for sym in TABLE1_ORDER:
        info = S.describe(sym)
        params[info.name] = {"value": float(tab[sym]), "exact": str(sp.nsimplify(tab[sym])),
                             "unit": info.unit, "source": "Table 1"}
    return {
        "parameters": params,
        "initial": {k: {"value": float(v), "source": "Table 2"} for k, v in TABLE2.items()},
        "choices": {k: {"value": float(v), "unit": u, "meaning": d}
                    for k, (v, u, d) in CHOICES.items()},
    }
