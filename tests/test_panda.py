"""The offline Panda: kinematics against Franka's published DH table, limits, cache, no network."""
import math
import os
import shutil
import subprocess
import sys
import textwrap

import numpy as np
import pytest
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.systems.framework import DiagramBuilder

from mmtrack.model import panda, urdf_arm

# Franka Emika's published (modified, Craig) DH parameters of the Panda: a_{i-1}, d_i, alpha_{i-1}.
DH = [
    (0.0, 0.333, 0.0),
    (0.0, 0.0, -math.pi / 2),
    (0.0, 0.316, math.pi / 2),
    (0.0825, 0.0, math.pi / 2),
    (-0.0825, 0.384, -math.pi / 2),
    (0.0, 0.0, math.pi / 2),
    (0.088, 0.0, math.pi / 2),
]
D_FLANGE = 0.107


def dh_flange_pose(q: np.ndarray) -> np.ndarray:
    def T(a, d, alpha, theta):
        ca, sa, ct, st = math.cos(alpha), math.sin(alpha), math.cos(theta), math.sin(theta)
        return np.array(
            [[ct, -st, 0, a], [st * ca, ct * ca, -sa, -d * sa], [st * sa, ct * sa, ca, d * ca], [0, 0, 0, 1]]
        )

    X = np.eye(4)
    for (a, d, alpha), theta in zip(DH, q):
        X = X @ T(a, d, alpha, theta)
    return X @ T(0.0, D_FLANGE, 0.0, 0.0)


def fixed_panda(collision="none", visual="none"):
    plant, _ = AddMultibodyPlantSceneGraph(DiagramBuilder(), 0.0)
    model = panda.add_panda(plant, "panda", collision, visual)
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("panda_link0", model))
    plant.Finalize()
    return plant, model


def test_forward_kinematics_matches_franka_dh():
    plant, model = fixed_panda()
    ctx = plant.CreateDefaultContext()
    rng = np.random.default_rng(0)
    lo, hi = plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits()
    flange = plant.GetFrameByName("panda_link8", model)
    for _ in range(50):
        q = rng.uniform(lo, hi)
        plant.SetPositions(ctx, q)
        X = flange.CalcPoseInWorld(ctx).GetAsMatrix4()
        np.testing.assert_allclose(X, dh_flange_pose(q), atol=1e-9)


def test_limits_actuators_and_inertias():
    plant, model = fixed_panda()
    np.testing.assert_allclose(plant.GetPositionLowerLimits(),
                               [-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973])
    np.testing.assert_allclose(plant.GetPositionUpperLimits(),
                               [2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973])
    np.testing.assert_allclose(plant.GetVelocityUpperLimits(), [2.175] * 4 + [2.61] * 3)
    np.testing.assert_allclose(plant.GetEffortUpperLimits(), [87.0] * 4 + [12.0] * 3)
    assert plant.num_actuators() == 7 and plant.num_positions() == 7  # fingers fixed
    link1 = plant.GetBodyByName("panda_link1", model)
    assert link1.default_mass() == pytest.approx(4.970684)  # the URDF's real inertias, not placeholders
    total = sum(plant.get_body(b).default_mass() for b in plant.GetBodyIndices(model))
    assert 17.0 < total < 18.5


def test_ready_posture_tcp_points_down():
    plant, model = fixed_panda()
    ctx = plant.CreateDefaultContext()
    plant.SetPositions(ctx, panda.PANDA.ready())
    X = plant.GetFrameByName("panda_hand_tcp", model).CalcPoseInWorld(ctx)
    np.testing.assert_allclose(X.rotation().matrix(), panda.PANDA.R_L0E.matrix(), atol=1e-9)
    np.testing.assert_allclose(
        X.translation() - plant.GetFrameByName("panda_hand", model).CalcPoseInWorld(ctx).translation(),
        [0, 0, -panda.p_HE[2]],
        atol=1e-9,
    )


@pytest.mark.parametrize("collision", ["mesh", "box", "sphere"])
def test_collision_variants(collision):
    plant, model = fixed_panda(collision=collision)
    n = sum(len(plant.GetCollisionGeometriesForBody(plant.get_body(b))) for b in plant.GetBodyIndices(model))
    assert n >= 10


def test_spheres_cover_their_boxes():
    rng = np.random.default_rng(1)
    for name, box in panda.link_boxes().items():
        spheres = urdf_arm.box_spheres(box)
        pts = np.array(box.p_LC) + (rng.uniform(-0.5, 0.5, (2000, 3)) * np.array(box.size))
        covered = np.zeros(len(pts), bool)
        for c, r in spheres:
            covered |= np.linalg.norm(pts - c, axis=1) <= r + 1e-12
        assert covered.all(), name


def test_coarse_visuals_are_small():
    folder = panda.prepare_panda()
    coarse = sum(f.stat().st_size for f in (folder / "collision").glob("*.obj"))
    full = sum(f.stat().st_size for f in (folder / "visual").glob("*.obj"))
    assert coarse < full / 20


def test_cache_is_keyed_and_interrupted_conversion_never_loads(tmp_path, monkeypatch):
    import importlib.metadata

    assert importlib.metadata.version("example-robot-data") in panda.cache_key()
    real_convert = urdf_arm.convert

    def interrupted(arm, src, dst):
        real_convert(arm, src, dst)
        (dst / "manifest.json").unlink()
        raise KeyboardInterrupt  # as if the user pressed Ctrl-C before the manifest was written

    monkeypatch.setattr(urdf_arm, "convert", interrupted)
    with pytest.raises(KeyboardInterrupt):
        panda.prepare_panda(tmp_path)
    assert not (tmp_path / panda.cache_key()).exists()
    assert [p.name for p in tmp_path.iterdir()] == []
    monkeypatch.setattr(urdf_arm, "convert", real_convert)
    folder = panda.prepare_panda(tmp_path)
    assert (folder / "manifest.json").is_file() and folder.name == panda.cache_key()
    assert panda.prepare_panda(tmp_path) == folder  # second call reuses the cache


@pytest.mark.skipif(shutil.which("unshare") is None, reason="needs util-linux unshare")
def test_loads_with_network_unreachable(tmp_path):
    """Convert into an empty cache and build the team inside a network namespace with no interfaces up."""
    probe = subprocess.run(["unshare", "-n", "true"], capture_output=True)
    if probe.returncode != 0:
        pytest.skip("unshare -n is not permitted here")
    code = textwrap.dedent(
        """
        import socket
        try:
            socket.create_connection(("pypi.org", 443), timeout=2)
            raise SystemExit("network reachable: the test proves nothing")
        except OSError:
            pass
        from pydrake.systems.framework import DiagramBuilder
        from mmtrack.config.scenario import load_scenario
        from mmtrack.model.initial import initial_configuration
        from mmtrack.model.team import add_team
        s = load_scenario("data/quick.yaml")
        team = add_team(DiagramBuilder(), s, initial_configuration(s), collision="mesh", visual="full")
        print("ok", team.plant.num_positions())
        """
    )
    env = dict(os.environ, MMTRACK_CACHE_DIR=str(tmp_path / "cache"))
    out = subprocess.run(
        ["unshare", "-n", sys.executable, "-c", code], capture_output=True, text=True, env=env, cwd=os.getcwd()
    )
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.strip() == "ok 37"
    assert (tmp_path / "cache" / panda.cache_key() / "manifest.json").is_file()
