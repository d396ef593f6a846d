"""Scenario files: the shipped ones load; every kind of bad input is one line naming the field (exit 2)."""
import dataclasses
import subprocess
import sys
import tomllib
from importlib import resources
from pathlib import Path

import numpy as np
import pytest
import yaml

from mmtrack.app.cli import main
from mmtrack.config.notebook import DATA_PACKAGE, scenario_path
from mmtrack.config.scenario import ScenarioError, load_scenario, scenario_from_dict

DATA = Path(__file__).resolve().parent.parent / "data"


def quick_dict() -> dict:
    return yaml.safe_load((DATA / "quick.yaml").read_text())


def test_shipped_scenarios_load():
    for path in sorted(DATA.glob("*.yaml")):
        s = load_scenario(path)
        assert 2 <= s.team.n_robots <= 6
        assert s.task.formula.strip()


def test_every_scenario_loads_through_the_package_resources(monkeypatch):
    """data/ is the package mmtrack.data: an installed mmtrack reads its scenarios without the repository."""
    shipped = sorted(f.name for f in resources.files(DATA_PACKAGE).iterdir() if f.name.endswith(".yaml"))
    assert shipped == sorted(p.name for p in DATA.glob("*.yaml"))
    for name in shipped:
        s = scenario_from_dict(yaml.safe_load((resources.files(DATA_PACKAGE) / name).read_text()), source=name)
        assert s == load_scenario(scenario_path(name.removesuffix(".yaml"))) == load_scenario(DATA / name)
    monkeypatch.setenv("MMTRACK_SHORT", "1")
    assert scenario_path().name == "quick.yaml"
    monkeypatch.setenv("MMTRACK_SHORT", "0")
    assert scenario_path().name == "paper.yaml"


def test_the_wheel_lists_every_package():
    """pyproject.toml lists the packages by hand (data/ is mapped to mmtrack.data): none is left out."""
    root = DATA.parent
    config = tomllib.loads((root / "pyproject.toml").read_text())["tool"]["setuptools"]
    on_disk = {str(p.parent.relative_to(root)).replace("/", ".") for p in (root / "mmtrack").rglob("__init__.py")}
    assert set(config["packages"]) == on_disk | {"mmtrack.data", "mmtrack.notebooks", "mmtrack.course.default"}


def test_paper_world_matches_the_paper(paper):
    assert paper.workspace.x == (-10.0, 10.0) and paper.workspace.y == (-10.0, 10.0)
    assert paper.object.start[2] == pytest.approx(0.6)
    assert "G[0,250](clearance >= 0.5)" in paper.task.formula
    names = {o.name for o in paper.obstacles}
    assert {"square_top", "triangle_left", "trapezoid_top", "roundabout"} <= names


def test_clearance_is_the_nearest_obstacle_prism(paper, quick):
    """`Scenario.clearance` (all edges at once) equals the minimum over the obstacles' own signed
    distances, on random points, points inside every obstacle and points above them."""
    rng = np.random.default_rng(2)
    for s in (paper, quick):
        (x0, x1), (y0, y1) = s.workspace.x, s.workspace.y
        inside, above = [], []
        for o in s.obstacles:
            xy = rng.dirichlet(np.ones(len(o.footprint)), 200) @ o.footprint  # convex combinations of the corners
            inside.append(np.column_stack([xy, rng.uniform(0.0, o.height, 200)]))
            above.append(np.column_stack([xy, o.height + rng.uniform(0.0, 1.0, 200)]))
        inside, above = np.concatenate(inside), np.concatenate(above)
        spread = rng.uniform([x0, y0, -0.5], [x1, y1, 2.5], (4000, 3))
        for p in (inside, above, spread):
            np.testing.assert_allclose(s.clearance(p), np.min([o.signed_distance(p) for o in s.obstacles], axis=0),
                                       rtol=0, atol=1e-12)
        assert s.clearance(inside).max() < 0 and s.clearance(above).min() > 0
        assert s.clearance(spread.reshape(40, 100, 3)).shape == (40, 100) and s.clearance(spread[0]).shape == ()
        assert s.clearance is s.clearance  # built once per scenario


def test_clearance_follows_the_scenario_it_belongs_to(quick):
    p = np.array([[0.0, 1.5, 0.6], [3.0, -3.0, 0.6]])
    assert quick.clearance(p)[0] < 0
    empty = dataclasses.replace(quick, obstacles=[])
    assert np.all(empty.clearance(p) == np.inf) and empty.clearance(p[0]).shape == ()
    assert quick.clearance(p)[0] < 0


def _edit(path_keys, value):
    d = quick_dict()
    target = d
    for k in path_keys[:-1]:
        target = target[k]
    target[path_keys[-1]] = value
    return d


BAD = [
    ("unknown key", _edit(["team", "n_robotz"], 3), "team.n_robotz", "unknown key"),
    ("wrong type", _edit(["object", "mass"], "heavy"), "object.mass", "number"),
    ("N too small", _edit(["team", "n_robots"], 1), "team.n_robots", "greater than or equal to 2"),
    ("N too large", _edit(["team", "n_robots"], 7), "team.n_robots", "less than or equal to 6"),
    ("zero mass", _edit(["object", "mass"], 0), "object.mass", "greater than 0"),
    ("negative size", _edit(["object", "size"], [0.5, -0.5, 0.1]), "object.size", "positive"),
    ("negative height", _edit(["obstacles", 0, "height"], -1.0), "obstacles[0].height", "greater than 0"),
    (
        "non-convex polygon",
        _edit(["obstacles", 0], {"name": "c", "height": 1, "polygon": [[0, 0], [2, 0], [1, 0.3], [2, 2], [0, 2]]}),
        "obstacles[0].polygon",
        "not convex",
    ),
    (
        "self-intersecting polygon",
        _edit(["obstacles", 0], {"name": "x", "height": 1, "polygon": [[0, 0], [1, 1], [1, 0], [0, 1]]}),
        "obstacles[0].polygon",
        "self-intersecting",
    ),
    (
        "obstacle outside workspace",
        _edit(["obstacles", 0, "box"], {"center": [3.9, 0.0], "size": [1.0, 1.0]}),
        "obstacles[0]",
        "outside the workspace",
    ),
    ("object start in obstacle", _edit(["object", "start"], [0.0, 1.5, 0.6]), "object.start", "inside obstacle"),
]


def _missing_formula():
    d = quick_dict()
    del d["task"]["formula"]
    return d


BAD.append(("missing required field", _missing_formula(), "task.formula", "required field is missing"))
# Issue 14's inputs that used to slip through, and the simulation section (Drake's config types).
SLIPPED = [
    ("infinite size", _edit(["object", "size"], [float("inf"), 0.5, 0.1]), "object.size[0]", "finite"),
    ("nan mass", _edit(["object", "mass"], float("nan")), "object.mass", "finite"),
    ("time step too large", _edit(["simulation"], {"plant": {"time_step": 5.0}}), "simulation.plant.time_step",
     "exceeds 0.02 s"),
    ("implicit bushing gains its legs cannot meet", _edit(["team", "bushing"], {"rotational_damping": 0.0}),
     "team.bushing", "rotational / translational damping 0 m^2 must lie in [0.0025, 0.04] m^2"),
    ("the explicit bushing needs small steps",
     _edit(["team", "grasp_model"], "bushing") | {"simulation": {"plant": {"time_step": 0.002}}},
     "simulation.plant.time_step", "exceeds 0.0015 s"),
    ("weld allows larger steps, not huge ones",
     _edit(["team", "grasp_model"], "weld") | {"simulation": {"plant": {"time_step": 0.05}}},
     "simulation.plant.time_step", "exceeds 0.01 s"),
    ("infinite time step", _edit(["simulation"], {"plant": {"time_step": float("inf")}}), "simulation.plant.time_step",
     "finite"),
    ("zero time step", _edit(["simulation"], {"plant": {"time_step": 0.0}}), "simulation.plant.time_step", "positive"),
    ("unknown plant key", _edit(["simulation"], {"plant": {"timestep": 0.001}}), "simulation.plant.timestep",
     "unknown key"),
    ("bad contact model", _edit(["simulation"], {"plant": {"contact_model": "soft"}}), "simulation.plant.contact_model",
     "not one of"),
    ("bad integrator", _edit(["simulation"], {"simulator": {"integration_scheme": "rk9"}}),
     "simulation.simulator.integration_scheme", "not one of"),
    ("old time_step key", _edit(["simulation"], {"time_step": 0.001}), "simulation.time_step",
     "moved to simulation.plant.time_step in format 3"),
    ("start below the floor", _edit(["object", "start"], [-2.5, 0.0, -0.2]), "object.start", "below the floor"),
]
BAD += SLIPPED


@pytest.mark.parametrize("label,data,field,reason", BAD, ids=[b[0] for b in BAD])
def test_bad_input_names_field(label, data, field, reason):
    with pytest.raises(ScenarioError) as e:
        scenario_from_dict(data)
    assert e.value.field == field
    assert reason in e.value.reason
    assert "\n" not in str(e.value)


@pytest.mark.parametrize("label,data,field,reason", BAD[:3], ids=[b[0] for b in BAD[:3]])
def test_cli_bad_input_exit_2_one_line(tmp_path, capsys, label, data, field, reason):
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(data))
    assert main(["check", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith(f"mmtrack: error: {field}:")


@pytest.mark.parametrize("label,data,field,reason", SLIPPED, ids=[b[0] for b in SLIPPED])
def test_cli_slipped_inputs_exit_2_one_line(tmp_path, capsys, label, data, field, reason):
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(data))
    assert main(["check", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith(f"mmtrack: error: {field}:") and reason in err


def test_margins_against_reach_radius(tmp_path, capsys):
    """A robustness margin at the reach radius can never be met (exit 2); a descent margin beyond it is explained."""
    path = tmp_path / "margin.yaml"
    path.write_text(yaml.safe_dump(_edit(["maps2"], {"robustness_margin": 0.25})))
    assert main(["check", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("mmtrack: error: maps2.robustness_margin: 0.25 m is not below")
    path.write_text(yaml.safe_dump(_edit(["maps2"], {"descent_margin": 0.3})))
    assert main(["check", str(path)]) == 0
    assert "samples descend towards those waypoints' centres" in capsys.readouterr().out


def test_malformed_yaml(tmp_path, capsys):
    path = tmp_path / "bad.yaml"
    path.write_text("name: quick\nteam: {n_robots: 3\nobject: [1, 2\n")
    assert main(["check", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("mmtrack: error: (yaml): malformed YAML at line")


def test_grasp_layout_unreachable(tmp_path, capsys):
    path = tmp_path / "far.yaml"
    path.write_text(yaml.safe_dump(_edit(["team", "formation_radius"], 1.6)))
    assert main(["check", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("mmtrack: error: team.formation_radius: robot 0 cannot reach")


def test_grasp_outside_object(tmp_path):
    with pytest.raises(ScenarioError) as e:
        scenario_from_dict(_edit(["team", "grasp_radius"], 0.4))
    assert e.value.field == "team.grasp_radius"


def test_check_cli_real_process():
    out = subprocess.run(
        [sys.executable, "-m", "mmtrack.app.cli", "check", str(DATA / "quick.yaml")], capture_output=True, text=True
    )
    assert out.returncode == 0, out.stderr
    assert "grasps reached" in out.stdout and out.stdout.strip().endswith("OK")
    missing = subprocess.run([sys.executable, "-m", "mmtrack.app.cli", "check", "/nonexistent.yaml"],
                             capture_output=True, text=True)
    assert missing.returncode == 2 and "Traceback" not in missing.stderr


def test_one_short_switch_for_the_notebooks_and_scenario_path(monkeypatch, capsys):
    from mmtrack.config.notebook import short_mode

    monkeypatch.setenv("MMTRACK_SHORT", "0")
    assert short_mode(True) is True and scenario_path().name == "quick.yaml"
    assert capsys.readouterr().out.startswith("short mode")
    assert short_mode() is True  # the setting holds for later cells
    assert short_mode(False) is False and scenario_path().name == "paper.yaml"
    assert capsys.readouterr().out.count("full mode") == 1
