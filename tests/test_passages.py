"""The narrowest static passage (`mmtrack.planning.passages`): the bound on a slot for two robots is the
hand computation, the passage geometry is right, and the binding configuration holds the grasp."""
from __future__ import annotations

import numpy as np
import pytest

from mmtrack.config.notebook import scenario_path
from mmtrack.config.scenario import read_yaml, scenario_with
from mmtrack.planning.passages import Passage, narrowest_static, narrowest_traversal


def two_robots(**values):
    return scenario_with(read_yaml(scenario_path("wall_gap")), {"team.n_robots": 2, **values})


@pytest.mark.parametrize("margin", [0.05, 0.1])
def test_slot_for_two_robots_is_a_base_and_its_margins(margin):
    """Two robots at formation angle 0 stand fore and aft of the object (single file). With the object's
    centre at the slot's entry face, the rear base stands inside the 1 m deep slot: across it, one base
    diameter and the margin on each side, w* = 2 (r + margin) = 0.70 m (0.80 m): the object (0.4 m
    across) and the arms (beside the base's axis, inside its diameter) need less."""
    s = two_robots()
    b = narrowest_static(s, "square", margin=margin)
    hand = 2 * (s.team.base.radius + margin)
    assert b.infeasible <= b.width <= b.infeasible + 0.01
    assert abs(b.width - hand) <= 0.01, (b.width, hand)
    assert b.complete and b.stations == 3


@pytest.mark.parametrize("shape", ["triangle", "trapezoid"])
def test_a_thin_tip_binds_statically_below_a_base_but_every_base_must_cross_it(shape):
    """Statically two robots hold the object across a triangle's tip or a trapezoid's short side with their
    bases before and after it: only the object (0.4 m) and its margins bind, 0.50 m. Carried across, each
    base's disc crosses the narrowest section too: the traversal bound is a base and its margins, 2 (r +
    margin) = 0.70 m, held by a base (not the object), the object's centre off the section."""
    s = two_robots()
    static = narrowest_static(s, shape)
    hand = 2 * (s.team.base.radius + s.footprint.obstacle_margin)
    assert static.base is None and static.width < hand - 0.1
    assert abs(static.width - (s.object.size[1] + 2 * s.footprint.obstacle_margin)) <= 0.01
    traversal = narrowest_traversal(s, shape)
    assert traversal.base in (0, 1) and abs(traversal.width - hand) <= 0.01, (traversal.width, hand)
    assert abs(traversal.station) > 0.3  # the object's centre a base's reach from the section
    assert traversal.infeasible <= traversal.width <= traversal.infeasible + 0.01


def test_wider_bases_need_a_wider_slot():
    s = two_robots(**{"team.base.radius": 0.35})
    assert abs(narrowest_static(s, "square").width - 2 * (0.35 + s.footprint.obstacle_margin)) <= 0.01


def test_canonical_passages_and_their_narrowest_sections():
    slot = Passage.canonical("square", depth=1.0)
    assert slot.lower[:, 1].max() == 0.0 and slot.upper[:, 1].min() == 0.0
    np.testing.assert_allclose(slot.stations(), [0.0, -0.5, 0.5])
    np.testing.assert_allclose(Passage.canonical("triangle").stations(), [0.0])
    with pytest.raises(ValueError, match="shape"):
        Passage.canonical("circle")


def test_passage_between_two_walls_of_a_world():
    """wall_gap's walls: a 1.7 m slot 1 m deep along x, found from the footprints alone."""
    s = scenario_with(read_yaml(scenario_path("wall_gap")), {})
    a, b = (o.footprint for o in s.obstacles)
    p = Passage.between(b, a, 1.2)
    assert p.upper[:, 1].min() == pytest.approx(0.0, abs=1e-12)
    assert p.stations().max() - p.stations().min() == pytest.approx(1.0)


def test_touching_footprints_are_no_passage():
    square = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    with pytest.raises(ValueError, match="w: the footprints touch or overlap, no passage between them"):
        Passage.between(square, square + [1.0, 0.0], 1.0, "w")
    assert np.isfinite(Passage.between(square, square + [0.0, 1.5], 1.0).yaw_WP)  # 0.5 m apart: a passage
