"""Hidden cases of notebook 06's `loop_tuning` (the autograder's only, never in the installed package): the
student's function on a second variant, a box heavier than any the notebook's check draws, so values tuned
by hand for the notebook's box (rather than computed from `object_mass_kg`) sag here."""
from __future__ import annotations

import numpy as np

from mmtrack.course.exercises.loop_tuning import draw_mass, variant_checks

HEAVIER_KG = (17.0, 21.0)  # the visible variants' boxes: MASS_KG, 10 to 16 kg


def cases(rng: np.random.Generator) -> list:
    """Six checks: one more closed loop, with a box of 17 to 21 kg drawn from the student's seed."""
    return variant_checks(draw_mass(rng, HEAVIER_KG))
