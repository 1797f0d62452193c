"""The two test tiers: which cases of a parametrized test run in ``dev.py test --fast``.

The whole suite runs every case; the fast tier keeps a representative of each group (one
wrong variant per equation, one fuzz build) and leaves the rest to the slow tier.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable

import pytest


def first_of_each(items: Iterable, group: Callable, ids: Callable | None = None) -> list:
    """``items`` as ``pytest.param``s, all but the first of each ``group(item)`` marked slow.

    Parameters
    ----------
    items : iterable
        The cases.
    group : callable
        The group of a case (e.g. its equation).
    ids : callable, optional
        Each case's id.

    Returns
    -------
    list
        The cases for ``pytest.mark.parametrize``.
    """
    seen, out = set(), []
    for item in items:
        key = group(item)
        marks = () if key not in seen else (pytest.mark.slow,)
        seen.add(key)
        out.append(pytest.param(item, marks=marks, id=None if ids is None else ids(item)))
    return out


def only(items: Iterable, fast: Iterable) -> list:
    """``items`` as ``pytest.param``s, the ones not in ``fast`` marked slow.

    Parameters
    ----------
    items : iterable
        The cases (strings, their own ids).
    fast : iterable
        The cases the fast tier keeps.

    Returns
    -------
    list
        The cases for ``pytest.mark.parametrize``.
    """
    keep = set(fast)
    return [pytest.param(v, marks=() if v in keep else (pytest.mark.slow,), id=str(v))
            for v in items]
