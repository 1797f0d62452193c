"""omip.model.controllers: the one registry of what each controller is."""

from __future__ import annotations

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

