"""Every check of a printed equation, by equation key: the one table the report reads.

The model's checks (Eqs. 1-22, 46-47) live in :mod:`derive.verify.checks_model`, the
controller's (Eqs. 23-45) in :mod:`derive.verify.checks_control`; both register with
:func:`derive.verify.verdict.register`.
"""

from __future__ import annotations

from derive.verify import checks_control, checks_model
from derive.verify.verdict import Check, Verdict

__all__ = ["CHECKS", "keys", "verdict"]

CHECKS: dict[str, Check] = {**checks_model.CHECKS, **checks_control.CHECKS}
"""Every registered check, in the paper's order."""


def keys() -> tuple[str, ...]:
    """The equation keys (``"12"``, ``"19:1/3"`` ...), in the paper's order.

    Returns
    -------
    tuple of str
        One key per printed relation or reading of it.
    """
    return tuple(CHECKS)


def verdict(key: str) -> Verdict:
    """The verdict on one printed equation (evaluated once, then cached).

    Parameters
    ----------
    key : str
        An equation key from :func:`keys`.

    Returns
    -------
    Verdict
        What was decided, how, under which assumption, with the correct form and a
        counterexample when it does not hold.

    Raises
    ------
    KeyError
        For a key that is not a printed equation.
    """
    if key not in CHECKS:
        raise KeyError(f"no printed equation {key!r}; known: {', '.join(CHECKS)}")
    return CHECKS[key]()
