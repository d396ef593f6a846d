"""The scenario files, installed as the package `mmtrack.data` (pyproject.toml maps it to this folder)."""
