"""Generated worlds: random scenarios (same format as data/*.yaml) for exercises, tests and benchmarks.

`generate_world(seed, n_robots, passages, task_kind)` returns the scenario mapping; `build_world`
returns it with the notes that `World.to_yaml()` writes as comments and a witness trajectory;
`write_world` writes the file atomically (`mmtrack world`). Same arguments, same file, byte for byte.

Layout (world frame, m). The object travels along +x through a rectangular workspace
[0, L] x [-H/2, H/2]. K barriers span the workspace in y, each a row of convex prisms 1.2 m high
(the paper's) with one passage: the two pieces bordering the gap give it its shape (square,
triangle, trapezoid, pentagon or hexagon tips, mirrored), `passage_width` wide at its narrowest:
less than the nominal formation's extent across the route for 3 and 4 robots, who have to
reconfigure (a pair stands fore and aft and passes in line; see `WorldParams`). The
footprint planner sees each piece as an axis-aligned super-ellipse around it grown by a base's
radius; the passage is widened (within the range) until those leave a base centre `base_corridor`
and the band in which the object keeps the task's clearance. At the edge (`margin` M, `mmtrack world
--margin M`) each passage is instead (1 + M) times `passage_bound`, the narrowest width that leaves a base
centre `base_corridor`, and never widened. Five and six robots carry a beam in two rows (BEAM, ROWS, as
data/beam.yaml); both criteria take the rows' `team_corridor` for `base_corridor`. The other pieces are boxes of at
most 2 m along y: a long box's super-ellipse bulges beyond its ends by ~19 % of its half-length
and would close the passage. After each barrier stands a waypoint
(the goal after the last), >= 1.5 m from every obstacle; each passage lies on the straight line
between the waypoints around it, which rises at most 0.12 m per m of x, so the planners' straight
segments cross it near its centre line. Free-standing obstacles stand away from every route.

Tasks (templates, `TASK_KINDS`): one conjunct per waypoint, then G[0, T](clearance >= c). Times
come from the route's length at `route_speed` (well below the task's 0.35 m/s) plus `passage_time`
per passage, rounded up to whole seconds. `World.witness` is a trajectory along the route that
satisfies the task: the templates' windows are consistent by construction.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace
from pathlib import Path

import numpy as np

from mmtrack.config.scenario import FootprintParams, Scenario, ScenarioError, scenario_from_dict
from mmtrack.core import layout
from mmtrack.core.atomic import atomic_file
from mmtrack.core.shapes import PolygonShape, SuperEllipse
from mmtrack.planning.passages import PASSAGE_SHAPES, piece_vertices

TASK_KINDS = ("sequence", "eventually", "until", "either", "patrol", "mixed")
MAX_PASSAGES = 6
MAX_OBJECT_SPEED = 0.35  # m/s, task.max_object_speed (the paper's)
OBSTACLE_HEIGHT = 1.2  # m, the paper's
OBJECT_HEIGHT = 0.6  # m, object centre above the floor
EDGE_MARGIN = 1.6  # m, object start and goal to the workspace's x ends (the formation spans ~1.05 m)
WAYPOINT_CLEARANCE = 1.5  # m, every waypoint to every obstacle
ROUTE_SLOPE = 0.12  # max |dy/dx| of the straight line between consecutive waypoints
WALL_PIECE = 2.0  # m, longest barrier box along y
BAND_MARGIN = 0.05  # m, the bases' corridor beyond the band where the object keeps its clearance, each side
GATE_MARGIN = 0.3  # m, where the witness enters and leaves a passage, before and after the barrier
PATROL_DISTANCE = 2.0  # m, goal to patrol point
FORMATION = {"formation_radius": 0.75, "grasp_radius": 0.18}
BASE_RADIUS = 0.3  # m, the scenario default
MAX_ROBOTS = 6
# Five or six robots carry data/beam.yaml's beam (1.8 m, 6 kg) in two rows along it: its formation.
ROWS_FROM = 5
BEAM = {"size": [1.8, 0.4, 0.1], "mass": 6.0}
ROWS = {"formation": "rows", "formation_radius": 0.69, "grasp_radius": 0.12, "row_spacing": 0.8}


@dataclass(frozen=True)
class WorldParams:
    """What a researcher may sweep; ranges (lo, hi) are drawn uniformly per world."""

    passage_width: tuple[float, float] = (1.4, 1.8)  # m, narrowest width of each passage
    # m, least free width for a base centre between the planner's super-ellipses: two bases abreast
    # (footprint.min_base_distance), which four robots filing through a passage need (at 0.6 m, enough for
    # 2 and 3, a team of 4 could not pass a square or triangle passage: seeds 17 and 212, 3 passages).
    base_corridor: float = 0.7
    barrier_depth: tuple[float, float] = (1.0, 1.6)  # m, barrier thickness along x
    workspace_width: tuple[float, float] = (8.0, 10.0)  # m, H
    region_length: tuple[float, float] = (3.6, 4.4)  # m, barrier face to face (the waypoint halfway)
    route_speed: float = 0.2  # m/s, the object's mean speed along the route, for the windows
    passage_time: float = 4.0  # s added to each leg through a passage (the team slows to reconfigure)
    clearance: float = 0.5  # m, the task's G[0, T](clearance >= c), the paper's
    reach_radius: float = 0.25  # m, eps of the reach predicates norm(p - w) <= eps
    window_slack: float = 4.0  # s, half-width of F and U windows around the nominal arrival
    dwell: float = 3.0  # s, c of F[a, b](G[0, c](reach w)) (patrol's waypoints)
    free_obstacles: tuple[int, int] = (0, 2)  # how many free-standing obstacles (inclusive range)
    # team.formation_angle_deg. 0 makes 3 and 4 robots widest across the route (+x) and puts a pair
    # fore and aft, in line with the passages: the footprint planner does not turn a pair reliably
    # (measured, `either` worlds, one alternative: 16/16 planned at 0 deg, 7/16 at 90, 4/16 at 60).
    formation_angle_deg: float = 0.0
    # Passages at the edge (`mmtrack world --margin M`): each passage `(1 + margin)` times the narrowest
    # width the team passes (`passage_bound`), not widened; None: drawn in `passage_width` and widened (today's).
    margin: float | None = None

    def problem(self) -> tuple[str, str] | None:
        """(field, reason) of the first inconsistent parameter, or None."""
        for name in ("passage_width", "barrier_depth", "workspace_width", "region_length", "free_obstacles"):
            lo, hi = getattr(self, name)
            if not 0 <= lo <= hi:
                return name, f"needs 0 <= lo <= hi, got ({lo}, {hi})"
        for name in ("route_speed", "clearance", "reach_radius", "dwell", "base_corridor"):
            if not getattr(self, name) > 0:
                return name, "must be positive"
        for name in ("passage_time", "window_slack"):
            if not getattr(self, name) >= 0:
                return name, "must be non-negative"
        if self.margin is not None and not 0 <= self.margin <= 1:
            return "margin", f"must be a fraction between 0 and 1, got {self.margin}"
        if not 2 * self.clearance < self.passage_width[0]:
            return "clearance", "twice the clearance must be below the narrowest passage width"
        if self.passage_width[1] > 2.0:
            return "passage_width", "at most 2 m (the passages stay narrower than the formation)"
        if self.barrier_depth[0] < 0.3:
            return "barrier_depth", "at least 0.3 m"
        if self.region_length[0] < 2 * WAYPOINT_CLEARANCE:
            return "region_length", f"at least {2 * WAYPOINT_CLEARANCE} m (the waypoint between barriers)"
        if self.workspace_width[0] < 8.0:
            return "workspace_width", "at least 8 m (room for the alternative waypoints of `either`)"
        if self.route_speed >= MAX_OBJECT_SPEED:
            return "route_speed", f"must be below max_object_speed {MAX_OBJECT_SPEED} m/s"
        return None


@dataclass(frozen=True)
class Station:
    """A waypoint of the route and how the task asks for it.

    `op`: G (hold a 1 s window), F (reach within a window), U (clearance until reached), FG (reach,
    then stay `dwell` s), either (reach A or B, on each side of an obstacle at `xy`), and for the
    goal: hold (stay to the end), patrol (alternate with `patrol_point`) or either (stay at A or B).
    """

    name: str
    op: str
    xy: tuple[float, float]
    alternatives: tuple[tuple[float, float], ...] = ()  # A, B for `either`
    patrol_point: tuple[float, float] | None = None

    @property
    def targets(self) -> tuple[tuple[float, float], ...]:
        """The points the route may pass through at this station."""
        return self.alternatives or (self.xy,)


@dataclass(frozen=True)
class World:
    """A generated scenario mapping, its YAML comments and a trajectory that satisfies its task."""

    scenario: dict
    header: tuple[str, ...]
    obstacle_notes: dict[int, str]  # comment line before obstacle i
    task_notes: tuple[str, ...]
    witness_times: np.ndarray = field(repr=False)  # (M,) s
    witness_xy: np.ndarray = field(repr=False)  # (M, 2) m, world frame; linear in between

    def to_scenario(self) -> Scenario:
        """The validated Scenario."""
        return scenario_from_dict(self.scenario, source=self.scenario["name"])

    def witness(self, t: np.ndarray) -> np.ndarray:
        """Object centre (N, 3) at times t (N,) s along the route: satisfies the task, at most
        `route_speed`, through each passage on its centre line (first alternative of each `either`)."""
        t = np.atleast_1d(np.asarray(t, float))
        xy = [np.interp(t, self.witness_times, self.witness_xy[:, i]) for i in range(2)]
        return np.column_stack(xy + [np.full_like(t, OBJECT_HEIGHT)])

    def to_yaml(self) -> str:
        """The commented YAML text (loads back to `scenario`)."""
        s = self.scenario
        lines = [f"# {h}".rstrip() for h in self.header]
        lines += [f"name: {s['name']}", f"seed: {s['seed']}", "", f"workspace: {_flow(s['workspace'])}", "",
                  "obstacles:"]
        for i, obs in enumerate(s["obstacles"]):
            if i in self.obstacle_notes:
                lines.append(f"  # {self.obstacle_notes[i]}")
            lines.append(f"  - {_flow(obs)}")
        lines += ["", f"object: {_flow(s['object'])}", "", "team:"]
        lines += [f"  {k}: {_flow(v)}" for k, v in s["team"].items()]
        lines += [""] + [f"# {n}" for n in self.task_notes] + ["task:"]
        task = s["task"]
        lines += [f"  {k}: {_flow(task[k])}" for k in ("constants", "horizon", "max_object_speed")]
        lines += ["  formula: |"] + [f"    {line}" for line in task["formula"].splitlines()]
        lines += ["", "# Stage parameters (defaults in mmtrack/config/scenario.py); footprint steps 1 per second."]
        lines += [f"{k}: {_flow(s[k])}" for k in ("maps2", "footprint")]
        return "\n".join(lines) + "\n"


def _num(v: float) -> float:
    """v rounded to the millimetre (or millisecond), without a negative zero."""
    return round(float(v), 3) + 0.0


def _flow(v) -> str:
    """YAML flow style for plain data (mappings, lists, numbers, identifier-like strings)."""
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k}: {_flow(x)}" for k, x in v.items()) + "}"
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_flow(x) for x in v) + "]"
    return repr(v) if isinstance(v, float) else str(v)


def team_layout(n_robots: int, angle_deg: float) -> layout.Layout:
    """The generated team's nominal layout (object frame, m): the ring of FORMATION for 2-4 robots at
    `angle_deg`, the rows of ROWS along the beam for 5 and 6."""
    if n_robots >= ROWS_FROM:
        return layout.rows(n_robots, ROWS["formation_radius"], ROWS["grasp_radius"], ROWS["row_spacing"])
    return layout.ring(n_robots, FORMATION["formation_radius"], FORMATION["grasp_radius"], angle_deg)


def formation_extent(n_robots: int, angle_deg: float) -> tuple[float, float]:
    """Extents (m) in x and in y (along and across the route) of the nominal formation at object
    yaw 0, bases included."""
    b = team_layout(n_robots, angle_deg).base_O
    along, across = b.max(axis=0) - b.min(axis=0) + 2 * BASE_RADIUS
    return float(along), float(across)


def team_corridor(n_robots: int, p: WorldParams) -> float:
    """The least free width (m) for a base centre that a passage leaves this team: `base_corridor` for
    the ring; for the rows, also the two rows abreast at their closest, each base at least
    footprint.reach_object_distance from the beam's centre (the reach band: the base not under the
    beam) with its nominal place along the beam."""
    if n_robots < ROWS_FROM:
        return p.base_corridor
    r, b = FootprintParams().reach_object_distance, team_layout(n_robots, 0.0).base_O
    need = [np.sqrt(np.clip(r**2 - b[b[:, 1] * side > 0, 0] ** 2, 0.0, None)).max() for side in (1, -1)]
    return max(p.base_corridor, float(sum(need)))


def team_passages(n_robots: int, p: WorldParams) -> WorldParams:
    """`p` as the barriers see it for this team: `base_corridor` the team's (`team_corridor`) and the top
    of `passage_width`, up to which a passage is widened, raised by as much as the corridor was."""
    corridor = team_corridor(n_robots, p)
    if corridor == p.base_corridor:
        return p
    lo, hi = p.passage_width
    return replace(p, base_corridor=corridor, passage_width=(lo, _num(hi + corridor - p.base_corridor)))


def _segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    ab = b - a
    u = np.clip(np.dot(p - a, ab) / max(float(np.dot(ab, ab)), 1e-12), 0.0, 1.0)
    return float(np.linalg.norm(p - a - u * ab))


# ------------------------------------------------------------------ barriers


def _rect(x0: float, x1: float, y0: float, y1: float) -> list[list[float]]:
    return [[_num(x0), _num(y0)], [_num(x1), _num(y0)], [_num(x1), _num(y1)], [_num(x0), _num(y1)]]


def planner_superellipses(polygons: list) -> list[SuperEllipse]:
    """The footprint planner's super-ellipses of `polygons` (its default margin and exponent), fitted
    where they stand, as `scenario_superellipses` does (the fit's result depends on the position)."""
    fp = FootprintParams()
    offset = BASE_RADIUS + fp.obstacle_margin
    return [PolygonShape.from_field(v).superellipse("", offset, fp.superellipse_exponent) for v in polygons]


def base_corridor(ses: list[SuperEllipse], x_range: tuple[float, float], y_pass: float) -> float:
    """Narrowest free width (m) along y around `y_pass`, over x in `x_range` (a barrier's depth),
    that the super-ellipses leave for a base centre ({F < rho} is forbidden); 0 if y_pass is covered."""
    step, half = 0.005, 400
    ys = y_pass + step * np.arange(-half, half + 1)
    width = np.inf
    for x in np.linspace(*x_range, 9):
        pts = np.column_stack([np.full_like(ys, x), ys])
        blocked = np.any([se.F(pts) < se.rho for se in ses], axis=0)
        if blocked[half]:
            return 0.0
        below, above = np.flatnonzero(blocked[:half]), np.flatnonzero(blocked[half:])
        lo = ys[below[-1]] if below.size else ys[0]
        hi = ys[half + above[0]] if above.size else ys[-1]
        width = min(width, hi - lo - step)
    return float(width)


@dataclass(frozen=True)
class _Barrier:
    x: tuple[float, float]  # faces, m
    y_pass: float  # passage centre, m
    shape: str
    width: float  # narrowest, m
    corridor: float  # for a base centre, m
    pieces: list[dict]


def _gap_pieces(k: int, shape: str, w: float, form: float, lengths: np.ndarray, x: tuple[float, float],
                y_pass: float, y_max: float) -> list[dict]:
    """Barrier k's pieces: the two bordering its passage (`shape`, `w` m wide at y_pass, `lengths` m along y,
    `form` as `piece_vertices`'s), then the wall boxes up to the workspace's edges y = +-y_max (m)."""
    (x0, x1), xc = x, 0.5 * (x[0] + x[1])
    out = []
    for side, sign, length in (("lower", -1.0, lengths[0]), ("upper", 1.0, lengths[1])):
        y_near = y_pass + sign * w / 2
        y_far = y_near + sign * length
        if sign * (sign * y_max - y_far) < 0.6:  # no room for a wall piece: reach the edge
            y_far = sign * y_max
        out.append({"name": f"b{k}_{shape}_{side}", "height": OBSTACLE_HEIGHT,
                    "polygon": piece_vertices(shape, form, xc, x1 - x0, y_near, y_far)})
        rest = sign * y_max - y_far
        n_walls = math.ceil(abs(rest) / WALL_PIECE - 1e-9)
        edges = [y_far + rest * i / max(n_walls, 1) for i in range(n_walls + 1)]
        for i in range(n_walls):
            y0, y1 = sorted((edges[i], edges[i + 1]))
            out.append({"name": f"b{k}_wall_{side}{i + 1}", "height": OBSTACLE_HEIGHT,
                        "polygon": _rect(x0, x1, y0, y1)})
    return out


def _gap_corridor(k: int, shape: str, pieces: list[dict], x: tuple[float, float], y_pass: float) -> float:
    """`base_corridor` (m) of the two pieces bordering barrier k's passage."""
    gap = planner_superellipses([o["polygon"] for o in pieces if o["name"].startswith(f"b{k}_{shape}_")])
    return base_corridor(gap, x, y_pass)


def _barrier(k: int, shape: str, x: tuple[float, float], y_pass: float, y_max: float, p: WorldParams,
             rng: np.random.Generator) -> _Barrier:
    """Barrier k, its passage centred at y_pass. The planner's super-ellipses of the gap pieces must
    leave a base centre `base_corridor`, and more than the band in which the object centre keeps
    the task's clearance (plus BAND_MARGIN each side): the bases' centroid follows the object. The
    width, drawn in `passage_width`, is widened up to the range's top; where that cannot help the
    shape's proportions are redrawn; as a last resort the passage is square at the widest.
    With `margin`, `_edge_barrier`."""
    if p.margin is not None:
        return _edge_barrier(k, shape, x, y_pass, y_max, p, rng)
    hi = p.passage_width[1]
    w, form, lengths = rng.uniform(*p.passage_width), rng.uniform(), rng.uniform(1.0, 1.5, size=2)
    for _ in range(12):
        w = round(w, 2)
        pieces = _gap_pieces(k, shape, w, form, lengths, x, y_pass, y_max)
        corridor = _gap_corridor(k, shape, pieces, x, y_pass)
        band = w - 2 * p.clearance + 2 * BAND_MARGIN
        if corridor >= max(p.base_corridor, band):
            return _Barrier(x, y_pass, shape, w, corridor, pieces)
        if corridor < band or w >= hi:  # widening does not help: other proportions
            form, lengths = rng.uniform(), rng.uniform(1.0, 1.5, size=2)
        else:
            w = min(w + p.base_corridor - corridor + 0.01, hi)
    pieces = _gap_pieces(k, "square", hi, form, lengths, x, y_pass, y_max)
    corridor = _gap_corridor(k, "square", pieces, x, y_pass)
    if corridor >= max(p.base_corridor, hi - 2 * p.clearance + 2 * BAND_MARGIN):
        return _Barrier(x, y_pass, "square", hi, corridor, pieces)
    raise ScenarioError("passage_width", f"a {hi} m square passage leaves a base centre {corridor:.2f} m between the "
                        f"footprint planner's super-ellipses: less than base_corridor {p.base_corridor} m or than "
                        f"the object's band at clearance {p.clearance} m")


def _edge_barrier(k: int, shape: str, x: tuple[float, float], y_pass: float, y_max: float, p: WorldParams,
                  rng: np.random.Generator) -> _Barrier:
    """Barrier k with its passage `(1 + margin)` times `passage_bound` wide (to the centimetre), never widened;
    the shape's proportions redrawn (at most 12 times) until the object's band (its clearance, plus
    BAND_MARGIN each side) lies within the bases' corridor."""
    for _ in range(12):
        form, lengths = rng.uniform(), rng.uniform(1.0, 1.5, size=2)
        w = round((1 + p.margin) * passage_bound(k, shape, form, lengths, x, y_pass, y_max, p), 2)
        pieces = _gap_pieces(k, shape, w, form, lengths, x, y_pass, y_max)
        corridor = _gap_corridor(k, shape, pieces, x, y_pass)
        if w > 2 * p.clearance and corridor >= w - 2 * p.clearance + 2 * BAND_MARGIN:
            return _Barrier(x, y_pass, shape, w, corridor, pieces)
    raise ScenarioError("margin", f"no {shape} passage {p.margin:g} above the bound keeps the object's band at "
                        f"clearance {p.clearance} m within the bases' corridor")


def passage_bound(k: int, shape: str, form: float, lengths: np.ndarray, x: tuple[float, float], y_pass: float,
                  y_max: float, p: WorldParams) -> float:
    """The narrowest width (m, to the millimetre) of barrier k's passage at which its pieces' super-ellipses
    leave a base centre `base_corridor` (the generator's criterion; bisected between twice the clearance and
    that plus 2 m: the corridor grows with the width)."""
    lo, hi = 2 * p.clearance, 2 * p.clearance + 2.0
    while hi - lo > 1e-3:
        w = 0.5 * (lo + hi)
        corridor = _gap_corridor(k, shape, _gap_pieces(k, shape, w, form, lengths, x, y_pass, y_max), x, y_pass)
        lo, hi = (lo, w) if corridor >= p.base_corridor else (w, hi)
    return round(hi, 3)


# ------------------------------------------------------------------ the generator


def _station_ops(kind: str, passages: int, rng: np.random.Generator) -> list[str]:
    """One op per waypoint: K - 1 between barriers, then the goal's."""
    inner = passages - 1
    if kind == "mixed":
        ops = [str(o) for o in rng.choice(["G", "F", "U", "FG", "either"], size=inner)]
        return ops + [str(rng.choice(["patrol", "either"] if passages == 1 else ["hold", "patrol", "either"]))]
    ops = [{"sequence": "G", "eventually": "F", "until": "U", "patrol": "FG", "either": "G"}[kind]] * inner
    ops.append("patrol" if kind == "patrol" else "hold")
    if kind == "either":
        ops[int(rng.integers(passages))] = "either"
    return ops


def _check_arguments(seed: int, n_robots: int, passages: int, task_kind: str) -> None:
    def integer(v) -> bool:
        return isinstance(v, (int, np.integer)) and not isinstance(v, bool)

    if not integer(seed) or seed < 0:
        raise ScenarioError("seed", f"must be a non-negative integer, got {seed!r}")
    if not integer(n_robots) or not 2 <= n_robots <= MAX_ROBOTS:
        raise ScenarioError("n_robots", f"must be between 2 and {MAX_ROBOTS}, got {n_robots!r}")
    if not integer(passages) or not 1 <= passages <= MAX_PASSAGES:
        raise ScenarioError("passages", f"must be between 1 and {MAX_PASSAGES}, got {passages!r}")
    if task_kind not in TASK_KINDS:
        raise ScenarioError("task_kind", f"must be one of {', '.join(TASK_KINDS)}, got {task_kind!r}")


def world_params(**params) -> WorldParams:
    """WorldParams with the given fields replaced; ScenarioError naming an unknown or bad one."""
    names = {f.name for f in fields(WorldParams)}
    for name in params:
        if name not in names:
            raise ScenarioError(name, f"unknown world parameter; known: {', '.join(sorted(names))}")
    p = replace(WorldParams(), **params)
    problem = p.problem()
    if problem:
        raise ScenarioError(*problem)
    return p


@dataclass(frozen=True)
class _Layout:
    y_max: float  # m, the workspace is [0, x_max] x [-y_max, y_max]
    x_max: float
    start: np.ndarray  # (2,) m, the object's
    faces: list[tuple[float, float]]  # per barrier, m
    passage_y: list[float]  # per barrier, m, the passage's centre
    stations: list[Station]  # the waypoint after each barrier
    split_half: list[float]  # per station, m, half-size of `either`'s obstacle


def _layout(rng: np.random.Generator, p: WorldParams, ops: list[str]) -> _Layout:
    """Where the start, barriers, passages and waypoints stand."""
    K = len(ops)
    y_max = round(rng.uniform(*p.workspace_width), 1) / 2

    # x: the start, then per barrier its faces and the waypoint (or goal) after it.
    start_x = EDGE_MARGIN
    face = start_x + rng.uniform(2.8, 3.4)
    faces, station_x = [], []
    for k in range(K):
        x0 = round(face, 2)
        x1 = round(x0 + rng.uniform(*p.barrier_depth), 2)
        faces.append((x0, x1))
        after = rng.uniform(*p.region_length) / 2 if k < K - 1 else rng.uniform(2.4, 3.0)  # to the waypoint
        station_x.append(round(x1 + after, 2))
        face = x1 + 2 * after
    x_max = round(station_x[-1] + EDGE_MARGIN, 2)

    # y: a random walk of the waypoints, bounded so that the formation (and `either`'s alternatives)
    # fit; each passage on the line between the waypoints before and after it.
    split_half = [round(rng.uniform(0.3, 0.45), 2) for _ in range(K)]  # of `either`'s obstacle
    y_free = y_max - 1.9
    start = np.array([start_x, round(rng.uniform(-y_free, y_free), 2)])
    prev, stations, passage_y = start, [], []
    for k in range(K):
        offset = split_half[k] + WAYPOINT_CLEARANCE + 0.05  # alternatives from the centre of `either`
        bound = y_max - EDGE_MARGIN - offset if ops[k] == "either" else y_free
        dx = station_x[k] - prev[0]
        y = round(float(np.clip(prev[1] + rng.uniform(-1, 1) * ROUTE_SLOPE * dx, -bound, bound)), 2)
        passage_y.append(round(prev[1] + (y - prev[1]) * (0.5 * sum(faces[k]) - prev[0]) / dx, 2))
        xy = (station_x[k], y)
        name = "goal" if k == K - 1 else f"w{k + 1}"
        if ops[k] == "either":
            stations.append(Station(name, "either", xy, ((xy[0], _num(y + offset)), (xy[0], _num(y - offset)))))
        elif ops[k] == "patrol":
            stations.append(Station(name, "patrol", xy,
                                    patrol_point=(xy[0], _num(y - math.copysign(PATROL_DISTANCE, y)))))
        else:
            stations.append(Station(name, ops[k], xy))
        prev = np.array(xy)

    return _Layout(y_max, x_max, start, faces, passage_y, stations, split_half)


def build_world(seed: int, n_robots: int, passages: int, task_kind: str = "sequence", **params) -> World:
    """The world for these arguments; `params` are fields of `WorldParams` (defaults documented there).

    The geometry depends on (seed, passages, task_kind, params), not on n_robots: the same world can
    be given to teams of 2, 3 and 4. Teams of 5 and 6 carry a beam in rows (BEAM, ROWS) and their
    passages are widened to the rows' corridor (`team_passages`); the draws after a widened passage
    differ. Raises ScenarioError naming the bad argument.
    """
    _check_arguments(seed, n_robots, passages, task_kind)
    p = world_params(**params)
    rng = np.random.default_rng(seed)
    K = passages
    ops = _station_ops(task_kind, K, rng)
    lay = _layout(rng, p, ops)
    shapes = [PASSAGE_SHAPES[i] for i in rng.permutation(len(PASSAGE_SHAPES))]
    bp = team_passages(n_robots, p)
    barriers = [_barrier(k + 1, shapes[k % len(shapes)], lay.faces[k], lay.passage_y[k], lay.y_max, bp, rng)
                for k in range(K)]
    segments, legs = _routes(lay.start, lay.stations, barriers)
    obstacles, notes = _obstacles(rng, p, lay, barriers, segments)
    formula, horizon, task_notes, times, xy = _task(p, lay.start, lay.stations, legs)
    scenario = _scenario_mapping(f"gen-s{seed}-n{n_robots}-k{K}-{task_kind}", seed, n_robots, p, lay, obstacles,
                                 formula, horizon)
    header = _header(seed, n_robots, K, task_kind, p, barriers)
    world = World(scenario, header, notes, task_notes, times, xy)
    world.to_scenario()  # the format's own checks: a generator bug fails here, never in a user's hands
    return world


def _routes(start: np.ndarray, stations: list[Station], barriers: list[_Barrier]
            ) -> tuple[list[tuple[np.ndarray, np.ndarray]], list[list[np.ndarray]]]:
    """The routes: a leg enters each passage on its centre line GATE_MARGIN before the barrier and
    leaves it as far after. Returns every alternative's straight segments (m), for placing the free
    obstacles, and each barrier's two gates (m)."""
    segments, legs = [], []
    prev_points = [start]
    for st, b in zip(stations, barriers):
        gate = [np.array([b.x[0] - GATE_MARGIN, b.y_pass]), np.array([b.x[1] + GATE_MARGIN, b.y_pass])]
        targets = [np.array(t) for t in st.targets]
        segments += [(a, gate[0]) for a in prev_points] + [(gate[0], gate[1])] + [(gate[1], t) for t in targets]
        legs.append(gate)
        prev_points = targets
        if st.patrol_point is not None:
            segments.append((np.array(st.xy), np.array(st.patrol_point)))
    return segments, legs


def _obstacles(rng: np.random.Generator, p: WorldParams, lay: _Layout, barriers: list[_Barrier],
               segments: list[tuple[np.ndarray, np.ndarray]]) -> tuple[list[dict], dict[int, str]]:
    """The barriers' pieces, the obstacle between each `either` waypoint's alternatives and the
    free-standing obstacles; with the comment line before each group (by obstacle index)."""
    obstacles, notes = [], {}
    for k, b in enumerate(barriers):
        notes[len(obstacles)] = (f"Barrier {k + 1}, x in [{b.x[0]}, {b.x[1]}]: {b.shape} passage, {b.width} m wide "
                                 f"at its narrowest (y in [{_num(b.y_pass - b.width / 2)}, "
                                 f"{_num(b.y_pass + b.width / 2)}]), {b.corridor:.2f} m free for a base centre.")
        obstacles += b.pieces
    for k, st in enumerate(lay.stations):
        if st.op == "either":
            notes[len(obstacles)] = (f"The obstacle between {st.name}'s alternatives {list(st.alternatives[0])} and "
                                     f"{list(st.alternatives[1])}: the object passes on either side.")
            size = _num(2 * lay.split_half[k])
            obstacles.append({"name": f"{st.name}_split", "height": OBSTACLE_HEIGHT,
                              "box": {"center": list(st.xy), "size": [size, size], "yaw_deg": 0}})
    free = _free_obstacles(rng, p, lay.faces, segments, lay.x_max, lay.y_max)
    if free:
        notes[len(obstacles)] = "Free-standing obstacles, away from the route."
        obstacles += free
    return obstacles, notes


def _scenario_mapping(name: str, seed: int, n_robots: int, p: WorldParams, lay: _Layout, obstacles: list[dict],
                      formula: str, horizon: int) -> dict:
    """The scenario file's mapping (lengths m, times s)."""
    rows = n_robots >= ROWS_FROM
    obj = BEAM if rows else {"size": [0.5, 0.5, 0.1], "mass": 2.0}
    team = {"n_robots": int(n_robots)} | (ROWS if rows else {
        "formation_radius": FORMATION["formation_radius"], "formation_angle_deg": _num(p.formation_angle_deg),
        "grasp_radius": FORMATION["grasp_radius"]})
    return {
        "name": name,
        "seed": int(seed),
        "workspace": {"x": [0, lay.x_max], "y": [-lay.y_max, lay.y_max]},
        "obstacles": obstacles,
        "object": obj | {"start": [*map(float, lay.start), OBJECT_HEIGHT], "yaw_deg": 0},
        "team": team,
        "task": {"constants": {"eps": p.reach_radius}, "horizon": horizon, "max_object_speed": MAX_OBJECT_SPEED,
                 "formula": formula},
        "maps2": {"descent_margin": 0.3},
        "footprint": {"n_steps": horizon},
    }


def _header(seed: int, n_robots: int, K: int, task_kind: str, p: WorldParams, barriers: list[_Barrier]
            ) -> tuple[str, ...]:
    """The file's opening comment: what the world is, how to make it again, how the formation fits."""
    along, across = formation_extent(n_robots, p.formation_angle_deg)
    widest = max(b.width for b in barriers)
    defaults = WorldParams()
    changed = [f"{f.name}={getattr(p, f.name)!r}" for f in fields(WorldParams)
               if getattr(p, f.name) != getattr(defaults, f.name)]
    margin = "" if p.margin is None else f" --margin {p.margin:g}"
    by_cli = changed == ([f"margin={p.margin!r}"] if margin else [])  # what `mmtrack world` can make
    carry = (f", carrying a {BEAM['size'][0]} m beam in two rows" if n_robots >= ROWS_FROM else "")
    return (
        f"Generated world: {K} barrier{'s' * (K > 1)} with one passage{' each' * (K > 1)}, {n_robots} mobile Pandas"
        f"{carry}, task `{task_kind}`.",
        f"Made by mmtrack.studies.worlds.build_world({seed}, {n_robots}, {K}, {task_kind!r}, "
        f"{', '.join(changed)})" if not by_cli else
        f"Made by `mmtrack world --seed {seed} --n-robots {n_robots} --passages {K} --task {task_kind}{margin} "
        "--out FILE`",
        "(the same arguments give the same file). Same format as data/paper.yaml, which documents it.",
        "",
        "The object travels along +x from its start to the goal. Each barrier spans the workspace in y.",
        f"The rows ({across:.2f} m across the route nominally, {along:.2f} m along it) close in on the beam where a "
        f"passage is narrower; each leaves a base centre at least {team_corridor(n_robots, p):.2f} m, the rows "
        "abreast at their closest." if n_robots >= ROWS_FROM else
        f"The passages, at most {widest} m wide, are narrower than the nominal formation ({across:.2f} m across the "
        "route), so the team reconfigures to pass." if across > widest else
        f"The nominal formation ({across:.2f} m across the route, {along:.2f} m along it) passes the passages (at most "
        f"{widest} m wide) in line.",
    )


def _free_obstacles(rng: np.random.Generator, p: WorldParams, faces: list[tuple[float, float]],
                    segments: list[tuple[np.ndarray, np.ndarray]], x_max: float, y_max: float) -> list[dict]:
    """Up to `free_obstacles` boxes or regular polygons, each 2.3 m plus 1.2 times its size from every
    route segment (the formation spans ~1.05 m around the object and the footprint planner's
    super-ellipses swell rotated shapes), 0.8 m from the barriers and 1 m from each other."""
    placed: list[tuple[np.ndarray, float]] = []
    out = []
    for i in range(int(rng.integers(p.free_obstacles[0], p.free_obstacles[1] + 1))):
        for _ in range(100):
            radius = rng.uniform(0.4, 0.7)  # circumscribed
            c = np.array([rng.uniform(radius, x_max - radius),
                          rng.uniform(-y_max + radius + 0.1, y_max - radius - 0.1)])
            if (all(_segment_distance(c, a, b) >= 2.3 + 1.2 * radius for a, b in segments)
                    and all(c[0] + radius + 0.8 <= x0 or c[0] - radius - 0.8 >= x1 for x0, x1 in faces)
                    and all(np.linalg.norm(c - c2) >= radius + r2 + 1.0 for c2, r2 in placed)):
                break
        else:
            continue
        placed.append((c, radius))
        name, center = f"pillar{i + 1}", [_num(c[0]), _num(c[1])]
        if rng.uniform() < 0.5:
            side = _num(radius * math.sqrt(2))
            out.append({"name": name, "height": OBSTACLE_HEIGHT,
                        "box": {"center": center, "size": [side, side], "yaw_deg": int(rng.integers(0, 90))}})
        else:
            m = int(rng.integers(5, 7))
            ang = rng.uniform(0, 2 * np.pi) + 2 * np.pi * np.arange(m) / m
            out.append({"name": name, "height": OBSTACLE_HEIGHT,
                        "polygon": [[_num(c[0] + radius * math.cos(t)), _num(c[1] + radius * math.sin(t))]
                                    for t in ang]})
    return out


def _reach(point) -> str:
    """The reach predicate of `point` (x, y in m) at the object's height."""
    return f"norm(p - [{_flow(_num(point[0]))}, {_flow(_num(point[1]))}, {OBJECT_HEIGHT}]) <= eps"


@dataclass
class _Witness:
    """The witness's keyframes so far: times (s) and points (m); linear in between."""

    times: list[float]
    xy: list[np.ndarray]

    def go(self, t_end: float, path: list[np.ndarray]) -> None:
        """Along `path` from the last keyframe, at constant speed, arriving at t_end."""
        pts = [self.xy[-1]] + path
        d = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
        t0 = self.times[-1]
        self.times.extend(t0 + (t_end - t0) * d[1:] / d[-1])
        self.xy.extend(path)

    def stay(self, t_end: float) -> None:
        """At the last keyframe's point until t_end."""
        self.times.append(t_end)
        self.xy.append(self.xy[-1])


def _task(p: WorldParams, start: np.ndarray, stations: list[Station], legs: list[list[np.ndarray]]
          ) -> tuple[str, int, tuple[str, ...], np.ndarray, np.ndarray]:
    """The formula (one conjunct per station, then the clearance), its horizon (s), the comment lines,
    and the witness: keyframe times (s) and points (m), through each passage's gates."""
    conjuncts, notes = [], ["Waypoints (x, y in m), the template's operator, nominal arrival:"]
    witness = _Witness([0.0], [start])
    prev_points = [start]
    for st, gate in zip(stations, legs):
        targets = [np.array(c) for c in st.targets]
        length = max(np.linalg.norm(gate[0] - a) + np.linalg.norm(gate[1] - gate[0]) + np.linalg.norm(b - gate[1])
                     for a in prev_points for b in targets)
        t = math.ceil(witness.times[-1] + length / p.route_speed + p.passage_time)
        witness.go(t, gate + [targets[0]])
        conjuncts += _station_conjuncts(p, st, t, witness)
        where = " or ".join(str(list(c)) for c in st.targets)
        notes.append(f"  {st.name} ({st.op}): {where} at {t} s"
                     + (f"; patrol point {list(st.patrol_point)}" if st.patrol_point else ""))
        prev_points = targets
    horizon = math.ceil(witness.times[-1])
    conjuncts.append(f"G[0, {horizon}](clearance >= {_num(p.clearance)})")
    return "\n& ".join(conjuncts) + "\n", horizon, tuple(notes), np.array(witness.times), np.array(witness.xy)


def _station_conjuncts(p: WorldParams, st: Station, t: int, witness: _Witness) -> list[str]:
    """The conjuncts of station `st`, reached at t (s) by the witness, which then does what they ask."""
    a, b = max(0, math.floor(t - p.window_slack)), math.ceil(t + p.window_slack)
    dwell = math.ceil(p.dwell)
    r = [_reach(c) for c in st.targets]
    if st.op == "G":
        witness.stay(t + 1)
        return [f"G[{t}, {t + 1}]({r[0]})"]
    if st.op == "F":
        return [f"F[{a}, {b}]({r[0]})"]
    if st.op == "U":
        return [f"((clearance >= {_num(p.clearance)}) U[{a}, {b}] ({r[0]}))"]
    if st.op == "FG":
        witness.stay(t + dwell)
        return [f"F[{a}, {b}](G[0, {dwell}]({r[0]}))"]
    if st.op == "either" and st.name != "goal":
        return [f"(F[{a}, {b}]({r[0]}) | F[{a}, {b}]({r[1]}))"]
    if st.op == "patrol":
        # Visit the goal and the patrol point within every `period` s: the witness shuttles
        # between them, at each every 2 d / v s.
        trip = PATROL_DISTANCE / p.route_speed
        period = math.ceil(2 * trip) + 4
        for i in range(math.ceil(2 * period / trip)):
            witness.go(t + (i + 1) * trip, [np.array(st.patrol_point if i % 2 == 0 else st.xy)])
        q = _reach(st.patrol_point)
        return [f"G[{t}, {t + period}](F[0, {period}]({r[0]}))", f"G[{t}, {t + period}](F[0, {period}]({q}))"]
    # hold, or `either` at the goal: stay at the goal (or at one of its alternatives) to the end
    witness.stay(t + 2)
    held = [f"G[{t}, {t + 2}]({x})" for x in r]
    return [held[0] if len(held) == 1 else f"({held[0]} | {held[1]})"]


def generate_world(seed: int, n_robots: int, passages: int, task_kind: str = "sequence", **params) -> dict:
    """The scenario mapping of `build_world(seed, n_robots, passages, task_kind, **params)`."""
    return build_world(seed, n_robots, passages, task_kind, **params).scenario


def write_world(world: World, path: str | Path, force: bool = False) -> None:
    """Write the world's YAML to `path` atomically (a temporary file beside it, then renamed).

    FileExistsError naming `--out` if the file exists and not `force`, or is a directory.
    """
    atomic_file(Path(path), lambda tmp: tmp.write_text(world.to_yaml()), force)
