"""Which notebook asks for which function, and the checker that grades it."""
from __future__ import annotations

from dataclasses import dataclass
from mmtrack.exercises.collision_potential import check_collision_potential
from mmtrack.exercises.formation_bases import check_formation_bases
from mmtrack.exercises.held_target import check_zero_order_hold
from mmtrack.exercises.hermite_basis import check_hermite_basis
from mmtrack.exercises.payload_pd_law import check_pd_law
from mmtrack.exercises.report import Checker
from mmtrack.exercises.superellipse import check_superellipse
from mmtrack.exercises.until_robustness import check_until_robustness


@dataclass(frozen=True)
class Exercise:
    """Which notebook (two-digit prefix) asks for which function, its checker, and what it is worth
    when graded (partial credit: the share of the checker's checks passed)."""

    notebook: str
    function: str
    check: Checker
    points: float = 10.0

    @property
    def label(self) -> str:
        return f"{self.notebook} {self.function}"


EXERCISES = (
    Exercise("00", "formation_bases", check_formation_bases),
    Exercise("01", "until_robustness", check_until_robustness),
    Exercise("02", "hermite_basis", check_hermite_basis),
    Exercise("03", "superellipse", check_superellipse),
    Exercise("04", "collision_potential", check_collision_potential),
    Exercise("05", "payload_pd_law", check_pd_law),
    Exercise("06", "held_target", check_zero_order_hold),
)
EXERCISE_TAG = "exercise"  # cell tag of the students' code cells


def exercise(notebook: str) -> Exercise:
    """The exercise of the notebook with this two-digit prefix."""
    return next(e for e in EXERCISES if e.notebook == notebook)
