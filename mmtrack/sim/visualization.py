"""Meshcat views of a scenario and the team (servers bind to localhost only), and in a notebook.

Inside a notebook, `inline_viewer(meshcat)` shows the live viewer in the output cell (where the
notebook's browser can reach the server), and `with embedded_scene(meshcat) as scene:` shows it while
the block runs and then embeds the scene (with the last published recording) as self-contained HTML
below it, so a re-opened notebook, or one on a hosted JupyterHub, still shows the robots. On a hosted
Jupyter the server keeps binding to localhost: install jupyter-server-proxy on the hub and set
MMTRACK_MESHCAT_PROXY=1, and the inline viewer goes through the hub's `proxy/<port>/` path instead of
the localhost URL. MMTRACK_MESHCAT_PORT=PORT pins the server's port
(default: the first free one from 7000).
"""
from __future__ import annotations

import html
import os
import re
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import TYPE_CHECKING
from urllib.parse import urlparse

import numpy as np
from pydrake.geometry import Meshcat, MeshcatParams, MeshcatVisualizer, Rgba, Sphere
from pydrake.math import RigidTransform
from pydrake.systems.framework import DiagramBuilder

from mmtrack.config.scenario import Scenario
from mmtrack.model.arm_model import Visual
from mmtrack.model.initial import initial_configuration
from mmtrack.model.team import Team, add_team

if TYPE_CHECKING:  # IPython only in a notebook: imported where the displays are made
    from IPython.display import HTML, IFrame

_MESHCAT: Meshcat | None = None


def start_meshcat() -> Meshcat:
    """A Meshcat server on localhost (one per process, reused), on the port MMTRACK_MESHCAT_PORT
    names or else the first free one from 7000. RuntimeError when it cannot listen there."""
    global _MESHCAT
    if _MESHCAT is None:
        port = os.environ.get("MMTRACK_MESHCAT_PORT")
        if port is not None and not port.isdigit():
            raise RuntimeError(f"MMTRACK_MESHCAT_PORT: not a port number, got {port!r}")
        _MESHCAT = Meshcat(MeshcatParams(host="localhost", port=None if port is None else int(port)))
    return _MESHCAT


def viewer_url(meshcat: Meshcat) -> str:
    """The URL a notebook's browser opens: the server's own, or the hub proxy's relative path with
    MMTRACK_MESHCAT_PROXY=1 (jupyter-server-proxy)."""
    if os.environ.get("MMTRACK_MESHCAT_PROXY", "0") == "1":
        return f"proxy/{urlparse(meshcat.web_url()).port}/"
    return meshcat.web_url()


def inline_viewer(meshcat: Meshcat, height: int = 480) -> IFrame:
    """The live Meshcat viewer inside the notebook's output (an IFrame of `viewer_url`)."""
    from IPython.display import IFrame

    return IFrame(viewer_url(meshcat), width="100%", height=height)


# What makes a page load from an address: a tag's src, href or data attribute, a fetch of a literal address
# other than a data: URL, a CSS url(http...). Meshcat's static page fetches only data: URLs (its scene).
_LOADS = re.compile(r"<(?:script|link|img|iframe|source|video|audio|embed|object)\b[^>]*?\b(?:src|href|data)\s*="
                    r"""|\bfetch\(\s*["'`](?!data:)|\burl\(\s*["']?https?:""", re.IGNORECASE)


def external_resources(page: str) -> list[str]:
    """Where an HTML page loads something from an address (tags, fetches, CSS urls): none in a self-contained page."""
    return _LOADS.findall(page)


def static_scene(page: str, height: int = 480) -> HTML:
    """An HTML page (e.g. `meshcat.StaticHtml()`) as an IPython display: an iframe holding the page itself
    (`srcdoc`), so the saved notebook shows it without any server."""
    from IPython.display import HTML

    return HTML(f'<div class="mmtrack-scene"><iframe srcdoc="{html.escape(page, quote=True)}" '
                f'style="width: 100%; height: {height}px; border: none"></iframe></div>')


@dataclass
class EmbeddedScene:
    """What `embedded_scene` embedded: `html` is the scene's static page (empty until the block ends)."""

    html: str = ""


@contextmanager
def embedded_scene(meshcat: Meshcat, height: int = 480, live: bool = True) -> Iterator[EmbeddedScene]:
    """Show the live viewer in the cell's output (`live`), run the block, then embed below it the scene as
    it then is, with the last published recording (`meshcat.StaticHtml()`, self-contained: Meshcat's
    JavaScript inside, a few MB with the coarse meshes) as `static_scene`."""
    from IPython.display import display

    if live:
        display(inline_viewer(meshcat, height))
    scene = EmbeddedScene()
    yield scene
    scene.html = meshcat.StaticHtml()
    display(static_scene(scene.html, height))


def show_points(meshcat: Meshcat, path: str, points_W: np.ndarray, radius: float = 0.08,
                rgba: tuple[float, float, float, float] = (0.1, 0.8, 0.2, 0.8)) -> None:
    """Draw world points (M, 3) as spheres under `path` (e.g. the task's waypoints)."""
    meshcat.Delete(path)
    for k, p in enumerate(np.atleast_2d(points_W)):
        meshcat.SetObject(f"{path}/{k}", Sphere(radius), Rgba(*rgba))
        meshcat.SetTransform(f"{path}/{k}", RigidTransform(p))


class TeamView:
    """The world and the team in Meshcat, built once; `show(q)` publishes plant positions q."""

    def __init__(self, scenario: Scenario, meshcat: Meshcat, visual: Visual = "coarse", q0: np.ndarray | None = None):
        """`q0`: the robots' default coordinates (default `team.initial_configuration(scenario)`)."""
        meshcat.Delete()
        builder = DiagramBuilder()
        q0 = initial_configuration(scenario) if q0 is None else q0
        self.team = add_team(builder, scenario, q0, collision="none", visual=visual)
        MeshcatVisualizer.AddToBuilder(builder, self.team.scene_graph, meshcat)
        self._diagram = builder.Build()
        self._context = self._diagram.CreateDefaultContext()

    def show(self, q: np.ndarray | None = None) -> None:
        """Publish positions q of the team plant (default: the consistent initial configuration)."""
        plant = self.team.plant
        plant.SetPositions(plant.GetMyMutableContextFromRoot(self._context),
                           plant.GetDefaultPositions() if q is None else q)
        self._diagram.ForcedPublish(self._context)


def show_team(scenario: Scenario, meshcat: Meshcat, q: np.ndarray | None = None, visual: Visual = "coarse") -> Team:
    """Show the world and the team (at `q`, default the consistent initial configuration) in Meshcat."""
    view = TeamView(scenario, meshcat, visual)
    view.show(q)
    return view.team
