"""The footprint planner's failures: `FootprintInfeasible`, naming the obstacles and times (s) where it
fails, and `FootprintTimeout`, its time budget spent."""
from __future__ import annotations

from mmtrack.config.scenario import ScenarioError


class FootprintInfeasible(ScenarioError):
    """The footprint problem has no solution; names the obstacle(s) and the times (s) where it fails.

    `spans` holds (obstacle, t_first, t_last) per obstacle (default: each obstacle over `times`);
    `replans` the re-plans of the object tried before giving up (`mmtrack.planning.plan.plan_offline`);
    `a_priori`: found before solving (`checks`), so no formulation has a solution either;
    `kind`: the constraint still violated (`violations`: "obstacle" where the bases overlap a super-ellipse,
    "step", "reach", ...; "" unknown).
    """

    def __init__(self, field_path: str, reason: str, obstacles: tuple[str, ...] = (),
                 times: tuple[float, float] | None = None, spans: tuple[tuple[str, float, float], ...] | None = None,
                 replans: tuple[dict, ...] = (), a_priori: bool = False, kind: str = ""):
        self.obstacles = obstacles
        self.kind = kind
        self.times = times
        self.spans = spans if spans is not None else tuple((o, *times) for o in obstacles) if times else ()
        self.replans = replans
        self.a_priori = a_priori
        super().__init__(field_path, reason)


class FootprintTimeout(FootprintInfeasible):
    """`footprint.time_budget_s` spent while solving; names the obstacles near the window it stopped at, or
    (`failed`) where the first formulation failed before the fallback ran out of time."""

    def __init__(self, *args, failed: bool = False, **kwargs):
        self.failed = failed
        super().__init__(*args, **kwargs)
