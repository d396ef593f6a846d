"""The Franka Panda arm, offline: example-robot-data's URDF with meshes converted for Drake.

Drake cannot use the package's .dae/.stl meshes, so `prepare_panda()` converts them once to
OBJ (+MTL) into a per-user cache (`$MMTRACK_CACHE_DIR`, else `$XDG_CACHE_HOME/mmtrack`, else
`~/.cache/mmtrack`). The cache folder is keyed to the source package's version and this
converter's version, is written into a temporary folder and renamed into place in one step,
and is valid only with its manifest: an interrupted conversion never leaves a cache that
later loads. Nothing is downloaded.

`PANDA` is the Panda's `ArmModel` (`mmtrack.model.arms.ARMS["panda"]`): everything the pipeline needs of it.
`add_panda()` adds one arm to a MultibodyPlant with the fingers fixed, the URDF's inertias,
position/velocity limits and joint actuators with the URDF effort limits. Collision
geometry is selectable: the full meshes (Drake uses their convex hulls), the paper's
bounding box per link, a sphere set covering each box (for AutoDiff signed distances,
which Drake supports only for pairs with a sphere), or none.
"""
from __future__ import annotations

import argparse
import importlib.metadata
import json
import math
import os
import shutil
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from mmtrack.core.atomic import atomic_dir
from mmtrack.model.arm_model import ArmModel, Collision, JointLimits, Visual

SOURCE_DIST = "example-robot-data"
CONVERTER_VERSION = 1  # raise it when the mesh conversion changes: the cache folder's name changes with it
PACKAGE_NAME = "mmtrack_panda"
HAND_BODY = "panda_hand"
# Panda TCP: 0.1034 m along the hand's z-axis (franka_description's panda_hand_tcp).
p_HE = np.array([0.0, 0.0, 0.1034])
FINGER_OPENING = 0.02  # m, each finger, fixed


def source_dir() -> Path:
    """The panda_description folder inside the installed example-robot-data package."""
    dist = importlib.metadata.distribution(SOURCE_DIST)
    path = Path(dist.locate_file("cmeel.prefix/share/example-robot-data/robots/panda_description"))
    if not (path / "urdf" / "panda.urdf").is_file():
        raise FileNotFoundError(f"{SOURCE_DIST} is installed but has no panda_description at {path}")
    return path


def cache_root() -> Path:
    """Per-user cache folder for converted assets."""
    if os.environ.get("MMTRACK_CACHE_DIR"):
        return Path(os.environ["MMTRACK_CACHE_DIR"])
    base = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache"))
    return base / "mmtrack"


def cache_key() -> str:
    return f"panda-erd{importlib.metadata.version(SOURCE_DIST)}-c{CONVERTER_VERSION}"


@dataclass(frozen=True)
class LinkBox:
    """Axis-aligned bounding box of a link's collision geometry in the link frame L (m)."""

    p_LC: tuple[float, float, float]
    size: tuple[float, float, float]


def _link_points(link: ET.Element, src: Path) -> np.ndarray:
    """All collision points of a URDF link in its frame: mesh vertices and box corners."""
    import trimesh

    pts = []
    for col in link.findall("collision"):
        origin = col.find("origin")
        xyz = np.array([float(v) for v in origin.get("xyz", "0 0 0").split()]) if origin is not None else np.zeros(3)
        rpy = [float(v) for v in origin.get("rpy", "0 0 0").split()] if origin is not None else [0, 0, 0]
        geom = col.find("geometry")
        mesh, box = geom.find("mesh"), geom.find("box")
        if mesh is not None:
            local = trimesh.load(_resolve(mesh.get("filename"), src), force="mesh").vertices
        elif box is not None:
            half = 0.5 * np.array([float(v) for v in box.get("size").split()])
            local = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * half
        else:
            continue
        pts.append(local @ _rpy_matrix(rpy).T + xyz)
    return np.vstack(pts) if pts else np.zeros((0, 3))


def _rpy_matrix(rpy: list[float]) -> np.ndarray:
    r, p, y = rpy
    Rx = np.array([[1, 0, 0], [0, math.cos(r), -math.sin(r)], [0, math.sin(r), math.cos(r)]])
    Ry = np.array([[math.cos(p), 0, math.sin(p)], [0, 1, 0], [-math.sin(p), 0, math.cos(p)]])
    Rz = np.array([[math.cos(y), -math.sin(y), 0], [math.sin(y), math.cos(y), 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


def _resolve(url: str, src: Path) -> Path:
    prefix = "package://example-robot-data/robots/panda_description/"
    if not url.startswith(prefix):
        raise ValueError(f"unexpected mesh URL in the Panda URDF: {url}")
    return src / url[len(prefix):]


def _convert(src: Path, dst: Path) -> None:
    """Convert every mesh of the Panda to OBJ under dst/{visual,collision}/ and write the manifest."""
    import trimesh
    from trimesh.exchange.obj import export_obj

    for kind in ("visual", "collision"):
        (dst / kind).mkdir(parents=True)
        for mesh_file in sorted((src / "meshes" / kind).iterdir()):
            if mesh_file.suffix.lower() not in (".dae", ".stl"):
                continue
            stem = mesh_file.stem
            loaded = trimesh.load(mesh_file)
            mtl = f"{stem}.mtl"
            text, textures = export_obj(loaded, include_texture=True, return_texture=True, mtl_name=mtl)
            (dst / kind / f"{stem}.obj").write_text(text)
            for name, data in (textures or {}).items():
                (dst / kind / name).write_bytes(data)
    root = ET.parse(src / "urdf" / "panda.urdf").getroot()
    boxes = {}
    for link in root.findall("link"):
        pts = _link_points(link, src)
        if len(pts):
            lo, hi = pts.min(axis=0), pts.max(axis=0)
            boxes[link.get("name")] = {"p_LC": ((lo + hi) / 2).tolist(), "size": (hi - lo).tolist()}
    manifest = {"key": cache_key(), "source": str(src), "link_boxes": boxes}
    (dst / "manifest.json").write_text(json.dumps(manifest, indent=1))


def prepare_panda(root: Path | None = None) -> Path:
    """Convert the Panda's meshes into the cache once; return the cache folder (atomic, idempotent)."""
    root = Path(root) if root is not None else cache_root()
    final = root / cache_key()
    if (final / "manifest.json").is_file():
        return final
    if final.exists():  # a stale folder without its manifest (an interrupted conversion)
        shutil.rmtree(final, ignore_errors=True)
    with atomic_dir(final, exists="keep") as tmp:  # a concurrent conversion that finished first wins
        _convert(source_dir(), tmp)
    return final


@lru_cache(maxsize=None)
def _assets() -> tuple[Path, ET.Element, dict[str, LinkBox]]:
    folder = prepare_panda()
    manifest = json.loads((folder / "manifest.json").read_text())
    boxes = {k: LinkBox(tuple(v["p_LC"]), tuple(v["size"])) for k, v in manifest["link_boxes"].items()}
    return folder, ET.parse(source_dir() / "urdf" / "panda.urdf").getroot(), boxes


def link_boxes() -> dict[str, LinkBox]:
    """The paper's per-link bounding boxes (link frame), keyed by link name."""
    return dict(_assets()[2])


def box_spheres(box: LinkBox, inflate: float = 1.15) -> list[tuple[np.ndarray, float]]:
    """Spheres (centre in the link frame, radius) whose union covers `box`.

    Spheres sit on the box's longest axis with radius `inflate` times the half-diagonal of
    its cross-section, spaced so that neighbouring spheres overlap over the whole section.
    """
    size = np.array(box.size)
    axis = int(np.argmax(size))
    others = [i for i in range(3) if i != axis]
    h = 0.5 * math.hypot(size[others[0]], size[others[1]])
    r = inflate * h
    spacing = 2.0 * math.sqrt(r * r - h * h)
    n = max(1, math.ceil(max(size[axis] - 2 * math.sqrt(max(r * r - h * h, 0.0)), 0.0) / spacing) + 1)
    centres = np.linspace(-0.5, 0.5, n) * max(size[axis] - spacing, 0.0) if n > 1 else np.zeros(1)
    out = []
    for c in centres:
        p = np.array(box.p_LC, float)
        p[axis] += c
        out.append((p, r))
    return out


def _fmt(v) -> str:
    return " ".join(f"{float(x):.9g}" for x in v)


def _set_visuals(link: ET.Element, visuals: list[ET.Element], visual: Visual) -> None:
    """The link's visual meshes: the full ones, the collision meshes in white (`coarse`), or none."""
    if visual == "none":
        return
    for v in visuals:
        mesh = v.find("geometry/mesh")
        if mesh is None:
            continue
        stem = Path(mesh.get("filename")).stem
        if visual == "coarse":
            mesh.set("filename", f"package://{PACKAGE_NAME}/collision/{stem}.obj")
            mat = ET.SubElement(v, "material", name="panda_white")
            ET.SubElement(mat, "color", rgba="0.92 0.92 0.92 1")
        else:
            mesh.set("filename", f"package://{PACKAGE_NAME}/visual/{stem}.obj")
        link.append(v)


def _set_collisions(link: ET.Element, collisions: list[ET.Element], collision: Collision, boxes: dict) -> None:
    """The link's collision geometry: its meshes, the paper's box, the spheres covering the box, or none."""
    name = link.get("name")
    if collision == "mesh":
        for c in collisions:
            mesh = c.find("geometry/mesh")
            if mesh is not None:
                mesh.set("filename", f"package://{PACKAGE_NAME}/collision/{Path(mesh.get('filename')).stem}.obj")
            link.append(c)
    elif collision in ("box", "sphere") and name in boxes:
        box = boxes[name]
        shapes = (
            [(np.array(box.p_LC), f'<box size="{_fmt(box.size)}"/>')]
            if collision == "box"
            else [(p, f'<sphere radius="{r:.9g}"/>') for p, r in box_spheres(box)]
        )
        for i, (p, shape) in enumerate(shapes):
            c = ET.SubElement(link, "collision", name=f"{name}_{collision}{i}")
            ET.SubElement(c, "origin", xyz=_fmt(p), rpy="0 0 0")
            g = ET.SubElement(c, "geometry")
            g.append(ET.fromstring(shape))


def _fix_joint(joint: ET.Element) -> None:
    """No safety controller or joint friction; the fingers welded FINGER_OPENING apart."""
    for el in joint.findall("safety_controller"):
        joint.remove(el)
    dyn = joint.find("dynamics")
    if dyn is not None:
        for attr in ("D", "K", "mu_coulomb", "mu_viscous"):
            dyn.attrib.pop(attr, None)
    if joint.get("name") in ("panda_finger_joint1", "panda_finger_joint2"):
        sign = 1.0 if joint.get("name").endswith("1") else -1.0
        joint.set("type", "fixed")
        origin = joint.find("origin")
        xyz = np.array([float(v) for v in origin.get("xyz").split()]) + [0.0, sign * FINGER_OPENING, 0.0]
        origin.set("xyz", _fmt(xyz))
        for tag in ("axis", "limit", "mimic", "dynamics"):
            for el in joint.findall(tag):
                joint.remove(el)


def panda_urdf(model_name: str, collision: Collision = "mesh", visual: Visual = "full") -> str:
    """URDF text of one Panda with fixed fingers and the chosen collision and visual geometry."""
    folder, source_root, boxes = _assets()
    root = ET.fromstring(ET.tostring(source_root))
    root.set("name", model_name)
    for link in root.findall("link"):
        visuals, collisions = link.findall("visual"), link.findall("collision")
        for el in visuals + collisions:
            link.remove(el)
        _set_visuals(link, visuals, visual)
        _set_collisions(link, collisions, collision, boxes)
    for joint in root.findall("joint"):
        _fix_joint(joint)
    return ET.tostring(root, encoding="unicode")


def add_panda(plant, model_name: str, collision: Collision = "mesh", visual: Visual = "full"):
    """Add one Panda (fingers fixed) to `plant` as model instance `model_name`, with actuators.

    Returns the ModelInstanceIndex. The arm's base link `panda_link0` is left floating: weld
    it to a base (see `mmtrack.model.team`). Actuators on panda_joint1..7 carry the URDF's effort
    limits (87 N*m for joints 1-4, 12 N*m for 5-7).
    """
    from pydrake.multibody.parsing import Parser

    folder = _assets()[0]
    parser = Parser(plant)
    parser.package_map().Add(PACKAGE_NAME, str(folder))
    (model,) = parser.AddModelsFromString(panda_urdf(model_name, collision, visual), "urdf")
    for name, effort in zip(PANDA.joints, joint_limits().effort):
        plant.AddJointActuator(f"{name}_motor", plant.GetJointByName(name, model), effort)
    return model


@lru_cache(maxsize=None)
def joint_limits() -> JointLimits:
    """The URDF's limits of panda_joint1..7: position (rad), velocity (rad/s), effort (N*m)."""
    limit = {j.get("name"): j.find("limit") for j in _assets()[1].findall("joint")}
    lower, upper, velocity, effort = (tuple(float(limit[n].get(k)) for n in PANDA.joints)
                                      for k in ("lower", "upper", "velocity", "effort"))
    return JointLimits(lower, upper, velocity, effort)


PANDA = ArmModel(
    name="panda",
    joints=tuple(f"panda_joint{i}" for i in range(1, 8)),
    base_frame="panda_link0",
    hand_body=HAND_BODY,
    tcp_frame="panda_hand_tcp",
    # Well conditioned, the hand pointing down in front of the base.
    q_ready=(0.0, -math.pi / 4, 0.0, -3 * math.pi / 4, 0.0, math.pi / 2, math.pi / 4),
    R_L0E_ready=((1.0, 0.0, 0.0), (0.0, -1.0, 0.0), (0.0, 0.0, -1.0)),  # x forward, z down
    # The fixed joints after panda_joint7 attach these to the TCP.
    hand_group=("panda_link7", "panda_link8", "panda_hand", "panda_leftfinger", "panda_rightfinger"),
    grasp_contact=("panda_hand", "panda_leftfinger", "panda_rightfinger"),
    add_to_plant=add_panda,
    prepare=prepare_panda,
    read_limits=joint_limits,
)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="Prepare the offline Panda model cache.")
    parser.add_argument("--prepare", action="store_true", help="convert the meshes into the cache (once)")
    args = parser.parse_args(argv)
    if args.prepare:
        print(f"Panda assets: {prepare_panda()}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
