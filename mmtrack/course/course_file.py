"""The course file (YAML): the assignments, each one's notebook, exercises, points, limits and settings.

The repository's `course/course.yaml` is the default (one assignment per notebook), installed as
package data (`mmtrack.course.default`), so `mmtrack grade` works without a course file. An exercise
names its checker as `module:name` (a dotted import path) or `file.py:name` (a path relative to the
course file): a course adds an exercise or changes its points without editing the package. A bad
file is one `CourseFileError`, `<file>: <field>: <reason>`, the field a dotted path into the file.
"""
from __future__ import annotations

import dataclasses
import functools
import importlib
import importlib.util
import math
import re
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import yaml

VISIBILITIES = ("hidden", "after_due_date", "after_published", "visible")  # Gradescope's test visibility
EXERCISE_KEYS = ("checker", "points", "hidden_checks", "timeout_s")
WRITTEN_ID = re.compile(r"[a-z][a-z0-9_]*")  # a written question's id: its cells' tags `written:<id>`


class CourseFileError(ValueError):
    """A course file that cannot be used as it is (message: `<file>: <field>: <reason>`)."""


@dataclass(frozen=True)
class Settings:
    """An assignment's grading settings: the limits of each exercise's worker, and when Gradescope shows
    the hidden checks."""

    timeout_s: float = 60.0
    memory_mb: int = 2048
    hidden_visibility: str = "after_published"


SETTINGS = tuple(f.name for f in dataclasses.fields(Settings))


@dataclass(frozen=True)
class Exercise:
    """Which notebook (its prefix, e.g. "03") asks for which function, its checker, what it is worth
    (partial credit: the share of the checks passed) and how many hidden checks it has."""

    notebook: str
    function: str
    check: Any  # mmtrack.course.exercises.report.Checker
    points: float = 10.0
    timeout_s: float | None = None  # the grader's wall-clock limit for this exercise, if above its default
    hidden_checks: int = 0  # cases in its hidden module (mmtrack.course.hidden), graded beside the visible ones

    @property
    def label(self) -> str:
        return f"{self.notebook} {self.function}"


@dataclass(frozen=True)
class Written:
    """A written question of an assignment, graded by hand (Gradescope's manual grading): its id, the
    tag of its cells in the notebook (`written-question:<id>`, `written:<id>`), and its points."""

    id: str
    points: float = 5.0


@dataclass(frozen=True)
class Assignment:
    """One Gradescope assignment: the notebook students submit, exactly the exercises it grades, and
    its written questions."""

    name: str
    notebook: str
    settings: Settings
    exercises: tuple[Exercise, ...]
    checker_files: tuple[Path, ...] = ()  # checkers given as files: the bundle carries them
    written: tuple[Written, ...] = ()


@dataclass(frozen=True)
class Course:
    """A course file: its path (the file paths in it are relative to its folder), the settings of
    every assignment that sets none of its own, and the assignments."""

    path: Path
    settings: Settings
    assignments: tuple[Assignment, ...]

    @property
    def hidden_dir(self) -> Path:
        """The hidden cases beside the course file (`mmtrack.course.hidden`): the repository's course/hidden."""
        return self.path.parent / "hidden"

    @property
    def exercises(self) -> tuple[Exercise, ...]:
        """Every exercise of the course, in the file's order."""
        return tuple(e for a in self.assignments for e in a.exercises)

    def of_notebook(self, notebook: str) -> tuple[Assignment, ...]:
        """The assignments whose students submit the notebook of this file name (e.g. `03_footprint_planner.ipynb`)."""
        return tuple(a for a in self.assignments if a.notebook == notebook)

    def assignment(self, name: str) -> Assignment:
        """The assignment `name`; a CourseFileError naming --assignment otherwise."""
        for a in self.assignments:
            if a.name == name:
                return a
        raise CourseFileError(f"--assignment: {name!r} is not an assignment of {self.path} "
                              f"(one of {', '.join(a.name for a in self.assignments)})")


def _number(value: Any, where: str, integer: bool = False) -> float:
    kind = "a whole number" if integer else "a number"
    if isinstance(value, bool) or not isinstance(value, int if integer else (int, float)):
        raise CourseFileError(f"{where}: must be {kind}, got {value!r}")
    if not math.isfinite(value) or value <= 0:
        raise CourseFileError(f"{where}: must be positive, got {value!r}")
    return value


def _mapping(value: Any, where: str, allowed: tuple[str, ...] | None = None, empty: bool = False) -> dict[str, Any]:
    if not isinstance(value, dict) or not (value or empty):
        raise CourseFileError(f"{where}: must be a mapping, got {value!r}")
    unknown = [k for k in value if allowed is not None and k not in allowed]
    if unknown:
        raise CourseFileError(f"{where}.{unknown[0]}: not a field (one of {', '.join(allowed or ())})")
    return value


def _settings(raw: dict[str, Any], where: str, base: Settings) -> Settings:
    fields = {name: raw[name] for name in SETTINGS if name in raw}
    for name in ("timeout_s", "memory_mb"):
        if name in fields:
            _number(fields[name], f"{where}.{name}", integer=name == "memory_mb")
    if fields.get("hidden_visibility", base.hidden_visibility) not in VISIBILITIES:
        raise CourseFileError(f"{where}.hidden_visibility: must be one of {', '.join(VISIBILITIES)}, "
                              f"got {fields['hidden_visibility']!r}")
    return dataclasses.replace(base, **fields)


def resolve_checker(spec: Any, where: str, folder: Path) -> tuple[Any, Path | None]:
    """The checker that `spec` names (`module:name` or `file.py:name`, relative to `folder`) and its
    file, if it is given as one."""
    if not isinstance(spec, str) or spec.count(":") != 1:
        raise CourseFileError(f"{where}: must be `module:name` or `file.py:name`, got {spec!r}")
    source, name = spec.split(":")
    path = None
    try:
        if source.endswith(".py"):
            path = (folder / source).resolve()
            module_spec = importlib.util.spec_from_file_location(f"mmtrack_course_{path.stem}", path)
            if not path.is_file() or module_spec is None or module_spec.loader is None:
                raise CourseFileError(f"{where}: {path}: no such file")
            module = importlib.util.module_from_spec(module_spec)
            module_spec.loader.exec_module(module)
        else:
            module = importlib.import_module(source)
    except ImportError as e:
        raise CourseFileError(f"{where}: cannot import {source} ({e})") from None
    check = getattr(module, name, None)
    if not callable(getattr(check, "judge", None)) or not callable(getattr(check, "cases", None)):
        raise CourseFileError(f"{where}: {source} has no checker `{name}` (made with @checker)")
    return check, path


def _exercise(function: str, raw: Any, where: str, notebook: str, folder: Path) -> tuple[Exercise, Path | None]:
    raw = _mapping(raw, where, EXERCISE_KEYS)
    if "checker" not in raw:
        raise CourseFileError(f"{where}.checker: missing (the exercise's checker, `module:name` or `file.py:name`)")
    check, path = resolve_checker(raw["checker"], f"{where}.checker", folder)
    hidden = raw.get("hidden_checks", 0)
    if isinstance(hidden, bool) or not isinstance(hidden, int) or hidden < 0:
        raise CourseFileError(f"{where}.hidden_checks: must be a whole number >= 0, got {hidden!r}")
    timeout = raw.get("timeout_s")
    return Exercise(notebook, function, check, float(_number(raw.get("points", 10.0), f"{where}.points")),
                    None if timeout is None else float(_number(timeout, f"{where}.timeout_s")), hidden), path


def _written(raw: Any, where: str) -> tuple[Written, ...]:
    questions = []
    for qid, fields in _mapping(raw, where).items():
        if not isinstance(qid, str) or not WRITTEN_ID.fullmatch(qid):
            raise CourseFileError(f"{where}.{qid}: a written question's id is lower case letters, digits and _")
        fields = _mapping(fields, f"{where}.{qid}", ("points",))
        questions.append(Written(qid, float(_number(fields.get("points", 5.0), f"{where}.{qid}.points"))))
    return tuple(questions)


def _assignment(name: str, raw: Any, settings: Settings, folder: Path) -> Assignment:
    where = f"assignments.{name}"
    raw = _mapping(raw, where, ("notebook", "exercises", "written", *SETTINGS))
    notebook = raw.get("notebook")
    if not isinstance(notebook, str) or not notebook.endswith(".ipynb"):
        raise CourseFileError(f"{where}.notebook: must be a notebook's file name (.ipynb), got {notebook!r}")
    built = [_exercise(str(f), e, f"{where}.exercises.{f}", notebook.removesuffix(".ipynb").split("_")[0],
                       folder)
             for f, e in _mapping(raw.get("exercises"), f"{where}.exercises").items()]
    written = _written(raw["written"], f"{where}.written") if "written" in raw else ()
    return Assignment(name, notebook, _settings(raw, where, settings), tuple(e for e, _ in built),
                      tuple(p for _, p in built if p is not None), written)


def parse_course(data: Any, path: Path) -> Course:
    """The course in `data` (parsed YAML) read from `path` (file paths in it are relative to its folder)."""
    try:
        data = _mapping(data, "course", ("settings", "assignments"))
        settings = _settings(_mapping(data.get("settings", {}), "settings", SETTINGS, empty=True), "settings",
                             Settings())
        assignments = tuple(_assignment(str(n), a, settings, Path(path).parent)
                            for n, a in _mapping(data.get("assignments"), "assignments").items())
        seen: dict[str, str] = {}
        for a in assignments:
            for e in a.exercises:
                if e.function in seen:
                    raise CourseFileError(f"assignments.{a.name}.exercises.{e.function}: already an exercise of "
                                          f"{seen[e.function]} (function names are unique in a course)")
                seen[e.function] = a.name
            for q in a.written:
                if f"written:{q.id}" in seen:
                    raise CourseFileError(f"assignments.{a.name}.written.{q.id}: already a written question of "
                                          f"{seen[f'written:{q.id}']} (ids are unique in a course)")
                seen[f"written:{q.id}"] = a.name
    except CourseFileError as e:
        raise CourseFileError(f"{path}: {e}") from None
    return Course(Path(path), settings, assignments)


def load_course(path: Path) -> Course:
    """The course file at `path`."""
    try:
        data = yaml.safe_load(Path(path).read_text())
    except OSError as e:
        raise CourseFileError(f"--course: {path}: {e.strerror.lower() if e.strerror else e}") from None
    except yaml.YAMLError as e:
        raise CourseFileError(f"{path}: not YAML ({str(e).splitlines()[0]})") from None
    return parse_course(data, path)


@functools.cache
def default_course() -> Course:
    """The repository's course file, as installed (`mmtrack.course.default`)."""
    with resources.as_file(resources.files("mmtrack.course.default") / "course.yaml") as path:
        return load_course(path)


def hidden_checks(check: Any) -> int:
    """How many hidden checks grading adds to the default course's exercise graded by `check` (0 if none)."""
    return sum(e.hidden_checks for e in default_course().exercises if e.check is check)
