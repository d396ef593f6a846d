"""Generated worlds (`mmtrack world`): every one passes `mmtrack check`, its passages are narrower than
the formation and wide enough for a base, its task is satisfiable, the file is the same for the same
seed, and sequence/eventually worlds plan end to end."""
from __future__ import annotations

import itertools
import json

import numpy as np
import pytest
import yaml

from mmtrack.app.checks import check_scenario
from mmtrack.app.cli import main
from mmtrack.app.run import run_job
from mmtrack.config.scenario import FootprintParams, Scenario, ScenarioError, load_scenario
from mmtrack.core.geometry import counter_clockwise, signed_distance_polygon
from mmtrack.model.formation import nominal_base_offsets_O
from mmtrack.planning.footprint import scenario_superellipses
from mmtrack.planning.footprint.violations import TOL as FEASIBILITY_TOL
from mmtrack.planning.plan import plan_offline
from mmtrack.planning.smoothing import sample_trajectory
from mmtrack.studies.worlds import (
    TASK_KINDS,
    WAYPOINT_CLEARANCE,
    WorldParams,
    base_corridor,
    build_world,
    generate_world,
    team_corridor,
)
from mmtrack.task.spec import task_formula
from mmtrack.task.stl import dense_robustness, predicates

# Every (N, K, task kind), each with its own seed.
CASES = [(i, n, k, kind) for i, (n, k, kind) in enumerate(itertools.product((2, 3, 4), (1, 2, 3), TASK_KINDS))]


def polygon_distance(a: np.ndarray, b: np.ndarray) -> float:
    """Distance (m) between two disjoint convex polygons; 0 if they touch (attained at a vertex)."""
    a, b = counter_clockwise(a), counter_clockwise(b)
    return float(max(0.0, min(signed_distance_polygon(a, b).min(), signed_distance_polygon(b, a).min())))


def barriers(s: Scenario) -> list[list]:
    """The obstacles of each barrier (named b<k>_...), in order."""
    out = []
    for obs in s.obstacles:
        if obs.name.startswith("b") and obs.name.split("_")[0][1:].isdigit():
            k = int(obs.name.split("_")[0][1:])
            out += [[] for _ in range(k - len(out))]
            out[k - 1].append(obs)
    return out


def passage(pieces: list) -> tuple[float, float, float]:
    """(narrowest width, centre y, x of the barrier's middle) of the one gap in a barrier, measured
    between its pieces; asserts the pieces span the workspace's y range but for that gap."""
    pieces = sorted(pieces, key=lambda o: o.footprint[:, 1].min())
    gaps = [(polygon_distance(a.footprint, b.footprint), a, b) for a, b in zip(pieces, pieces[1:])]
    open_ = [g for g in gaps if g[0] > 1e-9]
    assert len(open_) == 1, [o.name for o in pieces]
    width, below, above = open_[0]
    x = np.concatenate([o.footprint[:, 0] for o in pieces])
    return width, 0.5 * (below.footprint[:, 1].max() + above.footprint[:, 1].min()), 0.5 * (x.min() + x.max())


def formation_extents(s: Scenario) -> tuple[float, float]:
    """Extents (m) in x and y (along and across the route) of the nominal formation, bases included."""
    b = nominal_base_offsets_O(s)
    along, across = b.max(axis=0) - b.min(axis=0) + 2 * s.team.base.radius
    return float(along), float(across)


@pytest.mark.parametrize("seed,n,k,kind", CASES, ids=[f"s{c[0]}-n{c[1]}-k{c[2]}-{c[3]}" for c in CASES])
def test_generated_world_passes_check(seed, n, k, kind):
    world = build_world(seed, n, k, kind)
    s = world.to_scenario()
    lines = check_scenario(s)  # raises ScenarioError on any problem
    assert lines[0].startswith(f"scenario 'gen-s{seed}-n{n}-k{k}-{kind}'")
    assert s.team.n_robots == n and len(barriers(s)) == k

    (x0, x1), (y0, y1) = s.workspace.x, s.workspace.y
    base_with_margin = 2 * (s.team.base.radius + FootprintParams().obstacle_margin)
    along, across = formation_extents(s)
    for pieces in barriers(s):
        assert min(o.footprint[:, 1].min() for o in pieces) == y0 and max(o.footprint[:, 1].max() for o in pieces) == y1
        width, _, _ = passage(pieces)
        assert 1.4 - 1e-9 <= width <= 1.8 + 1e-9
        # 3 and 4 robots reconfigure; a pair, fore and aft, passes in line but not across
        assert base_with_margin < width < (across if n > 2 else along)
        assert all(o.height == 1.2 for o in pieces)

    # Every reach predicate (under G, F, U, | or nesting) has a centre well away from the obstacles.
    phi = task_formula(s)
    centres = np.array([q.center for q in predicates(phi) if q.center is not None])
    assert len(centres) >= k
    assert s.clearance(centres).min() >= WAYPOINT_CLEARANCE
    assert np.all((centres[:, 0] > x0 + 1.05) & (centres[:, 0] < x1 - 1.05)
                  & (centres[:, 1] > y0 + 1.05) & (centres[:, 1] < y1 - 1.05))

    # The task is satisfiable: the generator's witness along the route satisfies phi, clearance
    # included, at the route's speed (so well below max_object_speed).
    rob = dense_robustness(phi, world.witness, 0.0, s.task.horizon, 0.05)
    assert rob.value > 0.05, rob.describe_failing()
    t = np.linspace(0.0, s.task.horizon, 10001)
    speed = np.linalg.norm(np.diff(world.witness(t), axis=0), axis=1) / np.diff(t)
    assert speed.max() <= 0.2 + 1e-9 < s.task.max_object_speed
    np.testing.assert_allclose(world.witness(np.array([0.0]))[0], s.object.start)


def test_templates_use_their_operators():
    formula = {kind: generate_world(3, 3, 2, kind)["task"]["formula"] for kind in TASK_KINDS}
    assert all("G[0, " in f and "clearance >= 0.5" in f for f in formula.values())
    assert formula["sequence"].count("G[") == 3 and "F[" not in formula["sequence"]
    assert "F[" in formula["eventually"] and " U[" not in formula["eventually"]
    assert "(clearance >= 0.5) U[" in formula["until"]
    assert " | " in formula["either"]
    assert "(F[0, " in formula["patrol"] and "(G[0, 3](" in formula["patrol"]
    assert "_split" in str(generate_world(3, 3, 2, "either")["obstacles"])
    mixed = [generate_world(seed, 3, 3, "mixed")["task"]["formula"] for seed in range(6)]
    assert len(set(mixed)) == 6 and any(" | " in f for f in mixed) and any("(F[0, " in f for f in mixed)


def test_same_seed_same_file_different_seed_different_world(tmp_path, capsys):
    args = ["world", "--seed", "11", "--n-robots", "3", "--passages", "2", "--task", "mixed"]
    assert main(args + ["--out", str(tmp_path / "a.yaml")]) == 0
    assert main(args + ["--out", str(tmp_path / "b.yaml")]) == 0
    assert (tmp_path / "a.yaml").read_bytes() == (tmp_path / "b.yaml").read_bytes()
    worlds = [generate_world(seed, 3, 2, "sequence") for seed in range(8)]
    assert len({yaml.safe_dump(w["obstacles"]) for w in worlds}) == 8
    assert len({w["task"]["formula"] for w in worlds}) == 8


def test_team_size_changes_only_the_team():
    worlds = [generate_world(5, n, 2, "either") for n in (2, 3, 4)]
    for w in worlds[1:]:
        assert {k: v for k, v in w.items() if k not in ("team", "name")} == \
            {k: v for k, v in worlds[0].items() if k not in ("team", "name")}
    assert [w["team"]["n_robots"] for w in worlds] == [2, 3, 4]


def test_file_is_commented_and_loads_back(tmp_path):
    world = build_world(2, 4, 3, "patrol")
    text = world.to_yaml()
    assert yaml.safe_load(text) == world.scenario
    assert "mmtrack world --seed 2 --n-robots 4 --passages 3 --task patrol" in text
    assert text.count("# Barrier ") == 3 and "m wide at its narrowest" in text
    path = tmp_path / "w.yaml"
    path.write_text(text)
    s = load_scenario(path)
    assert s.name == "gen-s2-n4-k3-patrol" and s.seed == 2
    assert s.footprint.n_steps == s.task.horizon and s.maps2.descent_margin == 0.3


def test_cli_writes_refuses_and_overwrites(tmp_path, capsys):
    out = tmp_path / "sub" / "world.yaml"
    args = ["world", "--seed", "4", "--n-robots", "2", "--passages", "1", "--out", str(out)]
    assert main(args) == 0
    assert "gen-s4-n2-k1-sequence" in capsys.readouterr().out
    first = out.read_bytes()
    assert load_scenario(out).task.formula.startswith("G[")
    out.write_text("mine")
    assert main(args) == 2
    err = capsys.readouterr().err
    assert err == f"mmtrack: error: --out: {out} exists; use --force to overwrite it\n"
    assert out.read_text() == "mine"
    assert main(args + ["--force"]) == 0
    assert out.read_bytes() == first
    assert sorted(p.name for p in out.parent.iterdir()) == ["world.yaml"]  # no temporary file left
    assert main(["world", "--seed", "4", "--n-robots", "2", "--passages", "1", "--out", str(out / "x.yaml")]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"mmtrack: error: --out: cannot write {out / 'x.yaml'}: ") and err.count("\n") == 1


@pytest.mark.parametrize("option,value,message", [
    ("--passages", "0", "must be between 1 and 6, got 0"),
    ("--n-robots", "1", "must be between 2 and 6, got 1"),
    ("--n-robots", "7", "must be between 2 and 6, got 7"),
    ("--task", "zigzag", "must be one of sequence, eventually, until, either, patrol, mixed, got 'zigzag'"),
    ("--seed", "-3", "must be a non-negative integer, got -3"),
    ("--margin", "1.5", "must be a fraction between 0 and 1, got 1.5"),
])
def test_cli_bad_option_is_one_line(tmp_path, capsys, option, value, message):
    args = {"--seed": "1", "--n-robots": "3", "--passages": "2", "--task": "sequence"}
    args[option] = value
    out = tmp_path / "w.yaml"
    assert main(["world", *itertools.chain(*args.items()), "--out", str(out)]) == 2
    assert capsys.readouterr().err == f"mmtrack: error: {option}: {message}\n"
    assert not out.exists() and not list(tmp_path.iterdir())


def test_help_names_every_task_kind(capsys):
    with pytest.raises(SystemExit):
        main(["world", "--help"])
    help_text = " ".join(capsys.readouterr().out.split())
    assert all(kind in help_text for kind in TASK_KINDS)


def test_generator_parameters():
    s = build_world(7, 3, 3, "sequence", passage_width=(1.7, 1.75), clearance=0.55).to_scenario()
    assert all(1.7 - 1e-9 <= passage(pieces)[0] <= 1.75 + 1e-9 for pieces in barriers(s))
    assert "clearance >= 0.55" in s.task.formula
    assert "# Made by mmtrack.studies.worlds.build_world(7, 3, 3, 'sequence', passage_width=(1.7, 1.75))\n" in \
        build_world(7, 3, 3, "sequence", passage_width=(1.7, 1.75)).to_yaml()
    with pytest.raises(ScenarioError, match="^passage_wide: unknown world parameter"):
        build_world(7, 3, 3, passage_wide=(1.5, 1.6))
    with pytest.raises(ScenarioError, match=r"^passage_width: needs 0 <= lo <= hi"):
        build_world(7, 3, 3, passage_width=(1.8, 1.5))
    with pytest.raises(ScenarioError,
                       match=r"^passage_width: a 1.4 m square passage leaves a base centre 0\.\d\d m between"):
        build_world(7, 3, 3, passage_width=(1.4, 1.4), base_corridor=0.8)


def test_passages_at_the_edge(tmp_path, capsys):
    """`mmtrack world --margin M`: each passage (1 + M) times the narrowest width leaving a base centre 0.7 m
    between the planner's super-ellipses (at M = 0 that width itself), the same world otherwise."""
    corridors = {}
    for margin in (0.0, 0.25):
        out = tmp_path / f"m{margin}.yaml"
        args = ["world", "--seed", "5", "--n-robots", "3", "--passages", "2", "--margin", str(margin)]
        assert main([*args, "--out", str(out)]) == 0
        text = out.read_text()
        assert f"--task sequence --margin {margin:g} --out FILE`" in text.splitlines()[1]
        s = load_scenario(out)
        ses = scenario_superellipses(s)
        for pieces in barriers(s):
            _, y_pass, _ = passage(pieces)
            x = np.concatenate([o.footprint[:, 0] for o in pieces])
            corridors.setdefault(margin, []).append(base_corridor(ses, (x.min(), x.max()), y_pass))
        check_scenario(s)  # raises ScenarioError on any problem
    capsys.readouterr()
    assert all(0.7 - 0.01 <= c <= 0.7 + 0.02 for c in corridors[0.0])  # at the bound: 0.7 m to the centimetre
    assert all(c > 0.7 + 0.2 for c in corridors[0.25])
    default = build_world(5, 3, 2, "sequence").to_scenario()
    assert default.task.formula == s.task.formula and default.workspace == s.workspace


@pytest.mark.parametrize("seed,n,k,kind", [(0, 3, 3, "sequence"), (1, 2, 2, "either")])
def test_bases_have_room_between_the_planners_super_ellipses(seed, n, k, kind):
    """Measured on the footprint planner's own model of every obstacle, walls included."""
    s = build_world(seed, n, k, kind).to_scenario()
    ses = scenario_superellipses(s)
    for pieces in barriers(s):
        width, y_pass, _ = passage(pieces)
        x = np.concatenate([o.footprint[:, 0] for o in pieces])
        corridor = base_corridor(ses, (x.min(), x.max()), y_pass)
        # 0.6 m, and wider than the band where the object keeps 0.5 m of clearance, 5 cm each side
        assert corridor >= max(0.6, width - 2 * 0.5 + 2 * 0.05) - 0.01


def crossings_inside_passages(s: Scenario, traj) -> None:
    """The object crosses each barrier's middle inside its gap, with the task's clearance (0.5 m)."""
    t = np.linspace(traj.start_time(), traj.end_time(), 20001)
    p = sample_trajectory(traj, t)
    for pieces in barriers(s):
        width, y_pass, x_mid = passage(pieces)
        i = np.flatnonzero(np.diff(np.sign(p[:, 0] - x_mid)))
        assert len(i) >= 1
        assert np.all(np.abs(p[i, 1] - y_pass) <= width / 2 - 0.5 + 0.01)


def test_a_small_world_plans():
    s = build_world(1, 3, 1, "sequence").to_scenario()
    plan = plan_offline(s)
    summary = plan.summary()
    assert summary["stl_robustness_plan"] > 0 and summary["min_superellipse_margin"] >= -FEASIBILITY_TOL
    crossings_inside_passages(s, plan.object.object_trajectory)


@pytest.mark.slow
@pytest.mark.parametrize("seed,n,k,kind", [(10, 2, 2, "sequence"), (11, 3, 3, "sequence"),
                                           (12, 4, 2, "sequence"), (13, 2, 3, "eventually"),
                                           (14, 3, 2, "eventually"), (15, 4, 1, "eventually")])
def test_sequence_and_eventually_worlds_plan(seed, n, k, kind):
    s = build_world(seed, n, k, kind).to_scenario()
    plan = plan_offline(s)
    summary = plan.summary()
    assert summary["stl_robustness_plan"] > 0
    assert summary["min_superellipse_margin"] >= -FEASIBILITY_TOL and summary["min_base_distance_m"] >= 0.7 - 1e-6
    assert summary["min_clearance_m"] >= 0.5
    crossings_inside_passages(s, plan.object.object_trajectory)


@pytest.mark.slow
def test_patrol_world_whose_first_smoothing_fails_plans_with_the_next_seed():
    # gen-s35-n4-k2-mixed: seed 35's MAPS^2 plan meets phi, but smoothing rounds a patrol turn out
    # of the reach radius; plan_offline plans again with seed 36 (one re-plan, recorded).
    s = build_world(35, 4, 2, "mixed").to_scenario()
    plan = plan_offline(s)
    (replan,) = plan.replans
    assert replan["reason"].startswith("smoothing.sigma") and replan["seed"] == 35 and plan.object.seed == 36
    assert plan.summary()["stl_robustness_plan"] > 0


def rows_corridor_needed(s: Scenario) -> float:
    """The width (m) a base centre needs in a passage for the two rows abreast at their closest: each base
    footprint.reach_object_distance from the beam's centre at its nominal place along the beam."""
    b = nominal_base_offsets_O(s)
    r = s.footprint.reach_object_distance
    return sum(np.sqrt(np.clip(r**2 - b[b[:, 1] * side > 0, 0] ** 2, 0, None)).max() for side in (1, -1))


@pytest.mark.parametrize("seed,n,k,kind", [(0, 5, 2, "sequence"), (1, 6, 3, "either"), (2, 5, 4, "mixed"),
                                           (3, 6, 1, "patrol"), (4, 6, 2, "until")])
def test_five_and_six_robots_carry_a_beam_in_rows_through_passages_wide_enough(tmp_path, seed, n, k, kind):
    world = build_world(seed, n, k, kind)
    path = tmp_path / "w.yaml"
    path.write_text(world.to_yaml())
    s = load_scenario(path)
    assert yaml.safe_load(path.read_text()) == world.scenario
    check_scenario(s)  # raises ScenarioError on any problem
    assert s.team.n_robots == n and s.team.formation == "rows" and len(barriers(s)) == k
    assert 1.5 <= s.object.size[0] <= 2.0 and s.object.size[1] < 0.5 * s.object.size[0]
    # five robots: two rows of 3 and 2 (the corridor they need is narrower than six's)
    need = rows_corridor_needed(s)
    assert need == pytest.approx(team_corridor(n, WorldParams())) and need == pytest.approx(1.1 if n == 6 else 0.927,
                                                                                            abs=1e-3)
    _, across = formation_extents(s)
    assert across == pytest.approx(2 * (0.69 + 0.3))  # the rows nominally, wider than most passages
    ses = scenario_superellipses(s)
    for pieces in barriers(s):
        width, y_pass, _ = passage(pieces)
        x = np.concatenate([o.footprint[:, 0] for o in pieces])
        corridor = base_corridor(ses, (x.min(), x.max()), y_pass)
        assert corridor >= max(need, width - 2 * 0.5 + 2 * 0.05) - 0.01
        assert width <= 1.8 + need - 0.7 + 1e-9
    assert f"{n} mobile Pandas, carrying a 1.8 m beam in two rows" in path.read_text().splitlines()[0]
    # the task is satisfiable as at N = 2-4
    assert dense_robustness(task_formula(s), world.witness, 0.0, s.task.horizon, 0.05).value > 0.05


def test_six_robots_at_the_edge_get_the_rows_corridor(tmp_path, capsys):
    """`--margin 0` for six robots: each passage the narrowest width that leaves the rows' 1.1 m abreast."""
    out = tmp_path / "w.yaml"
    assert main(["world", "--seed", "5", "--n-robots", "6", "--passages", "2", "--margin", "0", "--out", str(out)]) == 0
    capsys.readouterr()
    s = load_scenario(out)
    ses = scenario_superellipses(s)
    for pieces in barriers(s):
        _, y_pass, _ = passage(pieces)
        x = np.concatenate([o.footprint[:, 0] for o in pieces])
        assert 1.1 - 0.01 <= base_corridor(ses, (x.min(), x.max()), y_pass) <= 1.1 + 0.02


@pytest.mark.parametrize("n", [5, 6])
def test_a_five_or_six_robot_world_plans(n):
    s = build_world(0, n, 1, "sequence").to_scenario()
    plan = plan_offline(s)
    summary = plan.summary()
    assert summary["stl_robustness_plan"] > 0 and summary["min_superellipse_margin"] >= -FEASIBILITY_TOL
    assert summary["min_base_distance_m"] >= s.footprint.min_base_distance - 1e-6
    crossings_inside_passages(s, plan.object.object_trajectory)


@pytest.mark.slow
@pytest.mark.parametrize("n", [5, 6])
def test_a_five_or_six_robot_world_runs_in_closed_loop(tmp_path, n):
    """gen-s0-n5|6-k1-sequence whole (about 40 s of task, ~70 s on a loaded 2-core machine): the beam through
    the passage."""
    s = build_world(0, n, 1, "sequence").to_scenario()
    outcome = run_job(s, tmp_path / "run", use_meshcat=False, show_progress=False)
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert outcome.exit_code == 0 and summary["success"], summary["failure_reasons"]
    assert summary["n_robots"] == n and summary["contacts"]["count"] == 0 and summary["stl_verdict"] == "satisfied"
    assert summary["min_obstacle_distance_m"] > 0.05
    (crossed,) = summary["passages"]
    assert crossed["width_m"] == pytest.approx(passage(barriers(s)[0])[0], abs=0.01)
