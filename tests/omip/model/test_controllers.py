"""omip.model.controllers: the one registry of what each controller is."""

from __future__ import annotations

import pytest

from omip.core.params import Params
from omip.model.controllers import CONTROLLER_TABLE, CONTROLLERS
from omip.model.loop import joint_applies


def test_the_controller_table_describes_every_controller():
    assert tuple(CONTROLLER_TABLE) == CONTROLLERS
    adaptive = {n for n, c in CONTROLLER_TABLE.items() if c.adaptive}
    assert adaptive == {"adaptive", "adaptive-projection"}
    assert {n for n, c in CONTROLLER_TABLE.items() if c.outer} == {"backstepping-outer"}
    paper = Params.paper()
    joint = {n for n in CONTROLLERS if joint_applies(paper, None, "decoupled", False, n)}
    assert joint == {"backstepping", "adaptive", "adaptive-projection"}
    assert not joint_applies(paper.with_(c=1e-3), None, "decoupled", False, "adaptive")


def test_joint_applies_takes_its_options_by_name():
    """The public signature: every argument by name, ``yaw_idle`` only by name (a positional
    boolean after the controller's name reads as another flag), and a heading in motion
    leaves no joint simplification."""
    paper = Params.paper()
    kw = {"params": paper, "controller_params": None, "plant": "decoupled", "saturate": False}
    assert joint_applies(**kw, controller="adaptive")
    assert not joint_applies(**kw, controller="adaptive", yaw_idle=False)
    with pytest.raises(TypeError):
        joint_applies(paper, None, "decoupled", False, "adaptive", True)
