"""Helpers shared by the notebooks: short mode and the shipped scenario files."""
from __future__ import annotations

import os
from importlib import resources
from pathlib import Path

DATA_PACKAGE = "mmtrack.data"  # the repository's data/ folder, installed with mmtrack (see pyproject.toml)


def short_mode() -> bool:
    """True when MMTRACK_SHORT=1 (tests): notebooks use data/quick.yaml and short runs."""
    return os.environ.get("MMTRACK_SHORT", "0") == "1"


def scenario_path(name: str | None = None) -> Path:
    """Path of a shipped scenario (data/NAME.yaml, found through the installed package, so it works
    from an installed mmtrack too): `name`, or quick.yaml in short mode and paper.yaml otherwise."""
    if name is None:
        name = "quick" if short_mode() else "paper"
    return Path(resources.files(DATA_PACKAGE) / f"{name}.yaml")
