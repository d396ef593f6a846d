"""Team layouts (mmtrack.core.layout, mmtrack.model.formation): the paper's ring for N = 2..6 and two rows
along a beam for five or six; the six-robot beam (data/beam.yaml) and a five-robot team plan and run."""
from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

from mmtrack.app.run import run_job
from mmtrack.config.errors import ScenarioError
from mmtrack.config.scenario import check_world, load_scenario
from mmtrack.model import formation


def team(s, **kw):
    return dataclasses.replace(s, team=dataclasses.replace(s.team, **kw))


@pytest.fixture(scope="module")
def beam():
    return load_scenario("beam")


@pytest.mark.parametrize("n", [2, 3, 4, 5, 6])
def test_ring_is_the_papers_layout(quick, n):
    s = team(quick, n_robots=n)
    th = math.radians(s.team.formation_angle_deg) + 2 * np.pi * np.arange(n) / n
    u = np.stack([np.cos(th), np.sin(th)], axis=1)
    assert np.array_equal(formation.nominal_base_offsets_O(s), s.team.formation_radius * u)
    assert np.array_equal(formation.grasp_points_O(s)[:, :2], s.team.grasp_radius * u)
    assert np.array_equal(formation.centroid_offset_W(s), np.zeros(2))
    assert formation.team_radius(s) == s.team.formation_radius


@pytest.mark.parametrize("n", [5, 6])
def test_rows_stand_along_the_beam_facing_it(beam, n):
    s = team(beam, n_robots=n)
    b, g = formation.nominal_base_offsets_O(s), formation.grasp_points_O(s)
    top = (n + 1) // 2
    assert (b[:top, 1] == s.team.formation_radius).all() and (b[top:, 1] == -s.team.formation_radius).all()
    assert np.array_equal(b[:, 0], g[:, 0])  # each base straight out from its grasp
    np.testing.assert_allclose(np.diff(b[:top, 0]), s.team.row_spacing)
    np.testing.assert_allclose(np.diff(b[top:, 0]), s.team.row_spacing)
    # every base's x-axis towards the beam, perpendicular to it
    np.testing.assert_allclose(np.cos(formation.nominal_base_yaws(s)), 0, atol=1e-12)
    np.testing.assert_allclose(np.sin(formation.nominal_base_yaws(s)), -np.sign(b[:, 1]))
    # the shorter row (five: two) sits between the longer row's robots: the centroid is off the axis
    np.testing.assert_allclose(formation.centroid_offset_W(s), [0, (2 * top - n) * s.team.formation_radius / n],
                               atol=1e-15)
    assert formation.team_radius(s) == pytest.approx(math.hypot(b[:, 0].max(), s.team.formation_radius))
    d = np.linalg.norm(b[:, None] - b[None], axis=-1)[np.triu_indices(n, 1)]
    assert d.min() >= s.footprint.min_base_distance


def test_rows_wider_than_the_beam_are_refused_naming_the_spacing(beam):
    with pytest.raises(ScenarioError, match=r"^team.row_spacing: grasp points lie outside the object's top face"):
        check_world(team(beam, row_spacing=1.0))


@pytest.mark.slow
@pytest.mark.parametrize("n", [6, 5])
def test_a_beam_team_plans_and_runs_through_a_gap_narrower_than_it(beam, tmp_path, n):
    """data/beam.yaml: a 1.9 m gap, the rows 1.98 m wide nominally; five robots leave the centroid offset."""
    s = team(beam, n_robots=n)
    outcome = run_job(s, tmp_path / "run", use_meshcat=False, show_progress=False, until=None if n == 6 else 14.0)
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert outcome.exit_code == 0 and summary["success"], summary["failure_reasons"]
    assert summary["n_robots"] == n and summary["contacts"]["count"] == 0
    assert summary["min_obstacle_distance_m"] > 0.05
    if n == 6:  # the whole task, and the gap crossed
        assert summary["stl_verdict"] == "satisfied" and summary["stl_robustness_executed"] > 0.1
        assert [p["width_m"] for p in summary["passages"]] == [pytest.approx(1.9)]
