"""An arm from example-robot-data's URDFs, offline: the preparation every such arm shares (`UrdfArm`).

Drake cannot use the package's .dae/.stl meshes, so `prepare(arm)` converts them once to OBJ (+MTL) into
a per-user cache (`$MMTRACK_CACHE_DIR`, else `$XDG_CACHE_HOME/mmtrack`, else `~/.cache/mmtrack`). Each
model's cache folder is keyed to its name, the source package's version and its converter's version, is
written into a temporary folder and renamed into place in one step, and is valid only with its manifest
(which also holds each link's bounding box): an interrupted conversion never leaves a cache that later
loads. Nothing is downloaded.

`urdf_text` rewrites the URDF for Drake: mesh URLs into the cache, the chosen collision geometry (the
meshes, whose convex hulls Drake uses; the bounding box per link; a sphere set covering each box, for
AutoDiff signed distances, which Drake supports only for pairs with a sphere; or none) and visual
geometry, no safety controllers or joint friction, after the model's own edits (`UrdfArm.edit`). `add`
parses it into a plant with joint actuators carrying the URDF's effort limits.
"""
from __future__ import annotations

import importlib.metadata
import json
import math
import os
import shutil
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from functools import lru_cache, partial
from pathlib import Path
from typing import Callable

import numpy as np

from mmtrack.core.atomic import atomic_dir
from mmtrack.model.arm_model import Collision, JointLimits, Visual

SOURCE_DIST = "example-robot-data"


@dataclass(frozen=True)
class UrdfArm:
    """Where one arm's files are in example-robot-data and how its URDF is edited for the pipeline."""

    name: str  # the cache folder's prefix
    description: str  # the package folder under robots/ (e.g. "panda_description")
    urdf: str  # the URDF, relative to the package folder
    meshes: str  # the folder holding visual/ and collision/ meshes, relative to the package folder
    package: str  # the package name the rewritten URDF's mesh URLs use
    converter_version: int  # raise it when the conversion changes: the cache folder's name changes with it
    # The model's own edits of the parsed URDF (fixed fingers, dropped links, an added tool, ...), applied
    # before anything else reads it (the link boxes included).
    edit: Callable[[ET.Element], None] = lambda root: None


@dataclass(frozen=True)
class LinkBox:
    """Axis-aligned bounding box of a link's collision geometry in the link frame L (m)."""

    p_LC: tuple[float, float, float]
    size: tuple[float, float, float]


def source_dir(arm: UrdfArm) -> Path:
    """The arm's package folder inside the installed example-robot-data package."""
    dist = importlib.metadata.distribution(SOURCE_DIST)
    path = Path(dist.locate_file(f"cmeel.prefix/share/example-robot-data/robots/{arm.description}"))
    if not (path / arm.urdf).is_file():
        raise FileNotFoundError(f"{SOURCE_DIST} is installed but has no {arm.description}/{arm.urdf} at {path}")
    return path


def cache_root() -> Path:
    """Per-user cache folder for converted assets."""
    if os.environ.get("MMTRACK_CACHE_DIR"):
        return Path(os.environ["MMTRACK_CACHE_DIR"])
    base = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache"))
    return base / "mmtrack"


def cache_key(arm: UrdfArm) -> str:
    return f"{arm.name}-erd{importlib.metadata.version(SOURCE_DIST)}-c{arm.converter_version}"


def _link_points(arm: UrdfArm, link: ET.Element, src: Path) -> np.ndarray:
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
            local = trimesh.load(_resolve(arm, mesh.get("filename"), src), force="mesh").vertices
        elif box is not None:
            half = 0.5 * np.array([float(v) for v in box.get("size").split()])
            local = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * half
        else:
            continue
        pts.append(local @ rpy_matrix(rpy).T + xyz)
    return np.vstack(pts) if pts else np.zeros((0, 3))


def rpy_matrix(rpy: list[float]) -> np.ndarray:
    """URDF's roll-pitch-yaw (rad) as a rotation matrix: R_z(y) R_y(p) R_x(r)."""
    r, p, y = rpy
    Rx = np.array([[1, 0, 0], [0, math.cos(r), -math.sin(r)], [0, math.sin(r), math.cos(r)]])
    Ry = np.array([[math.cos(p), 0, math.sin(p)], [0, 1, 0], [-math.sin(p), 0, math.cos(p)]])
    Rz = np.array([[math.cos(y), -math.sin(y), 0], [math.sin(y), math.cos(y), 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


def _resolve(arm: UrdfArm, url: str, src: Path) -> Path:
    prefix = f"package://example-robot-data/robots/{arm.description}/"
    if not url.startswith(prefix):
        raise ValueError(f"unexpected mesh URL in the {arm.name} URDF: {url}")
    return src / url[len(prefix):]


def convert(arm: UrdfArm, src: Path, dst: Path) -> None:
    """Convert every mesh of the arm to OBJ under dst/{visual,collision}/ and write the manifest."""
    import trimesh
    from trimesh.exchange.obj import export_obj

    for kind in ("visual", "collision"):
        (dst / kind).mkdir(parents=True)
        for mesh_file in sorted((src / arm.meshes / kind).iterdir()):
            if mesh_file.suffix.lower() not in (".dae", ".stl"):
                continue
            stem = mesh_file.stem
            loaded = trimesh.load(mesh_file)
            mtl = f"{stem}.mtl"
            text, textures = export_obj(loaded, include_texture=True, return_texture=True, mtl_name=mtl)
            (dst / kind / f"{stem}.obj").write_text(text)
            for name, data in (textures or {}).items():
                (dst / kind / name).write_bytes(data)
    root = source_root(arm, src)
    boxes = {}
    for link in root.findall("link"):
        pts = _link_points(arm, link, src)
        if len(pts):
            lo, hi = pts.min(axis=0), pts.max(axis=0)
            boxes[link.get("name")] = {"p_LC": ((lo + hi) / 2).tolist(), "size": (hi - lo).tolist()}
    manifest = {"key": cache_key(arm), "source": str(src), "link_boxes": boxes}
    (dst / "manifest.json").write_text(json.dumps(manifest, indent=1))


def prepare(arm: UrdfArm, root: Path | None = None) -> Path:
    """Convert the arm's meshes into the cache once; return the cache folder (atomic, idempotent)."""
    root = Path(root) if root is not None else cache_root()
    final = root / cache_key(arm)
    if (final / "manifest.json").is_file():
        return final
    if final.exists():  # a stale folder without its manifest (an interrupted conversion)
        shutil.rmtree(final, ignore_errors=True)
    with atomic_dir(final, exists="keep") as tmp:  # a concurrent conversion that finished first wins
        convert(arm, source_dir(arm), tmp)
    return final


def source_root(arm: UrdfArm, src: Path) -> ET.Element:
    """The arm's URDF from the package folder `src`, parsed, with the model's edits."""
    root = ET.parse(src / arm.urdf).getroot()
    arm.edit(root)
    return root


@lru_cache(maxsize=None)
def _assets(arm: UrdfArm) -> tuple[Path, ET.Element, dict[str, LinkBox]]:
    folder = prepare(arm)
    manifest = json.loads((folder / "manifest.json").read_text())
    boxes = {k: LinkBox(tuple(v["p_LC"]), tuple(v["size"])) for k, v in manifest["link_boxes"].items()}
    return folder, source_root(arm, source_dir(arm)), boxes


def link_boxes(arm: UrdfArm) -> dict[str, LinkBox]:
    """The per-link bounding boxes (link frame) of the arm's collision geometry, keyed by link name."""
    return dict(_assets(arm)[2])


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


def fmt(v) -> str:
    """A vector as URDF text."""
    return " ".join(f"{float(x):.9g}" for x in v)


def _set_visuals(arm: UrdfArm, link: ET.Element, visuals: list[ET.Element], visual: Visual) -> None:
    """The link's visual meshes: the full ones, the collision meshes in white (`coarse`), or none."""
    if visual == "none":
        return
    for v in visuals:
        mesh = v.find("geometry/mesh")
        if mesh is None:
            continue
        stem = Path(mesh.get("filename")).stem
        if visual == "coarse":
            mesh.set("filename", f"package://{arm.package}/collision/{stem}.obj")
            mat = ET.SubElement(v, "material", name=f"{arm.name}_white")
            ET.SubElement(mat, "color", rgba="0.92 0.92 0.92 1")
        else:
            mesh.set("filename", f"package://{arm.package}/visual/{stem}.obj")
        link.append(v)


def _set_collisions(arm: UrdfArm, link: ET.Element, collisions: list[ET.Element], collision: Collision,
                    boxes: dict) -> None:
    """The link's collision geometry: its meshes, its box, the spheres covering the box, or none."""
    name = link.get("name")
    if collision == "mesh":
        for c in collisions:
            mesh = c.find("geometry/mesh")
            if mesh is not None:
                mesh.set("filename", f"package://{arm.package}/collision/{Path(mesh.get('filename')).stem}.obj")
            link.append(c)
    elif collision in ("box", "sphere") and name in boxes:
        box = boxes[name]
        shapes = (
            [(np.array(box.p_LC), f'<box size="{fmt(box.size)}"/>')]
            if collision == "box"
            else [(p, f'<sphere radius="{r:.9g}"/>') for p, r in box_spheres(box)]
        )
        for i, (p, shape) in enumerate(shapes):
            c = ET.SubElement(link, "collision", name=f"{name}_{collision}{i}")
            ET.SubElement(c, "origin", xyz=fmt(p), rpy="0 0 0")
            g = ET.SubElement(c, "geometry")
            g.append(ET.fromstring(shape))


def _plain_joint(joint: ET.Element) -> None:
    """No safety controller or joint friction."""
    for el in joint.findall("safety_controller"):
        joint.remove(el)
    dyn = joint.find("dynamics")
    if dyn is not None:
        for attr in ("D", "K", "mu_coulomb", "mu_viscous"):
            dyn.attrib.pop(attr, None)


def urdf_text(arm: UrdfArm, model_name: str, collision: Collision = "mesh", visual: Visual = "full") -> str:
    """URDF text of one arm with the chosen collision and visual geometry and the model's edits."""
    folder, source_root, boxes = _assets(arm)
    root = ET.fromstring(ET.tostring(source_root))
    root.set("name", model_name)
    for link in root.findall("link"):
        visuals, collisions = link.findall("visual"), link.findall("collision")
        for el in visuals + collisions:
            link.remove(el)
        _set_visuals(arm, link, visuals, visual)
        _set_collisions(arm, link, collisions, collision, boxes)
    for joint in root.findall("joint"):
        _plain_joint(joint)
    return ET.tostring(root, encoding="unicode")


def add(arm: UrdfArm, joints: tuple[str, ...], plant, model_name: str, collision: Collision = "mesh",
        visual: Visual = "full"):
    """Add one arm to `plant` as model instance `model_name`, actuators on `joints` with the URDF's effort
    limits; returns the ModelInstanceIndex (its base link left floating)."""
    from pydrake.multibody.parsing import Parser

    parser = Parser(plant)
    parser.package_map().Add(arm.package, str(_assets(arm)[0]))
    (model,) = parser.AddModelsFromString(urdf_text(arm, model_name, collision, visual), "urdf")
    for name, effort in zip(joints, joint_limits(arm, joints).effort):
        plant.AddJointActuator(f"{name}_motor", plant.GetJointByName(name, model), effort)
    return model


@lru_cache(maxsize=None)
def joint_limits(arm: UrdfArm, joints: tuple[str, ...]) -> JointLimits:
    """The URDF's limits of `joints`: position (rad), velocity (rad/s), effort (N*m)."""
    limit = {j.get("name"): j.find("limit") for j in _assets(arm)[1].findall("joint")}
    lower, upper, velocity, effort = (tuple(float(limit[n].get(k)) for n in joints)
                                      for k in ("lower", "upper", "velocity", "effort"))
    return JointLimits(lower, upper, velocity, effort)


def model_functions(arm: UrdfArm, joints: tuple[str, ...]) -> dict[str, Callable]:
    """`ArmModel`'s `add_to_plant`, `prepare` and `read_limits` for the URDF arm `arm` actuated on `joints`."""
    return {"add_to_plant": partial(add, arm, joints), "prepare": partial(prepare, arm),
            "read_limits": partial(joint_limits, arm, joints)}
