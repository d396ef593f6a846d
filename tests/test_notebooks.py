"""Notebook hygiene (like Drake's tutorials lint): stripped outputs, the standard first cells,
inline plots only, algorithms imported only from mmtrack, and each stage's closing exercise in
the standard form. Running them is nbval's job (make test)."""
import ast
import json
import re
from pathlib import Path

import pytest

from mmtrack.course.build import solution_path, strip_solution
from mmtrack.course.exercises import EXERCISE_TAG, EXERCISES

ROOT = Path(__file__).resolve().parent.parent
NOTEBOOKS = sorted((ROOT / "notebooks").glob("*.ipynb"))
FIRST_CODE = (
    "from mmtrack.config.notebook import scenario_path, short_mode\n\n"
    "SHORT = short_mode()  # short_mode(True) switches this notebook and scenario_path to quick runs\n"
    'SCENARIO = None  # the world: a shipped scenario by name ("paper", "quick") or a scenario file; None: by the mode'
)
# Modules a notebook may import besides mmtrack: data, plotting, widgets and Drake's viewers/types.
ALLOWED = {
    "mmtrack", "numpy", "pandas", "matplotlib", "ipywidgets", "IPython", "dataclasses", "math", "time",
    "os", "pathlib", "json", "tempfile", "pydrake.geometry", "pydrake.math", "pydrake.trajectories",
}


def cells(nb_path):
    return json.loads(nb_path.read_text())["cells"]


def test_there_are_notebooks():
    assert any(p.name.startswith("00_") for p in NOTEBOOKS)


@pytest.mark.parametrize("nb", NOTEBOOKS, ids=lambda p: p.name)
def test_committed_stripped(nb):
    for c in cells(nb):
        if c["cell_type"] == "code":
            assert c.get("outputs") == [] and c.get("execution_count") is None, "strip outputs before committing"


@pytest.mark.parametrize("nb", NOTEBOOKS, ids=lambda p: p.name)
def test_standard_first_cells(nb):
    cs = cells(nb)
    number = nb.name[:2]
    assert cs[0]["cell_type"] == "markdown" and "".join(cs[0]["source"]).startswith(f"# {number} ")
    first_code = next(c for c in cs if c["cell_type"] == "code")
    # A notebook may import more of mmtrack.config.notebook and add settings of its own (UPPER_CASE) after.
    imports, rest = "".join(first_code["source"]).strip().split("\n", 1)
    standard_import, standard_rest = FIRST_CODE.split("\n", 1)
    (imported,) = ast.parse(imports).body
    assert isinstance(imported, ast.ImportFrom) and imported.module == "mmtrack.config.notebook"
    assert {"scenario_path", "short_mode"} <= {a.name for a in imported.names}, standard_import
    assert rest.startswith(standard_rest)
    settings = ast.parse(rest[len(standard_rest):]).body
    assert all(isinstance(s, ast.Assign) and all(isinstance(t, ast.Name) and t.id.isupper() for t in s.targets)
               for s in settings), "after SHORT and SCENARIO only settings: UPPER_CASE = ..."


@pytest.mark.parametrize("nb", NOTEBOOKS, ids=lambda p: p.name)
def test_inline_plots_and_mmtrack_algorithms(nb):
    for c in cells(nb):
        if c["cell_type"] != "code":
            continue
        src = "".join(c["source"])
        assert not re.search(r"%matplotlib\s+(notebook|widget|ipympl)", src)
        python = "\n".join(line for line in src.splitlines() if not line.lstrip().startswith(("%", "!")))
        for node in ast.walk(ast.parse(python)):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                names = [node.module or ""]
            for name in names:
                assert any(name == m or name.startswith(m + ".") for m in ALLOWED), f"{nb.name} imports {name}"


@pytest.mark.parametrize("nb", NOTEBOOKS, ids=lambda p: p.name)
def test_checks_its_own_numbers(nb):
    assert any("assert " in "".join(c["source"]) for c in cells(nb) if c["cell_type"] == "code")


@pytest.mark.parametrize("nb", NOTEBOOKS, ids=lambda p: p.name)
def test_ends_with_its_exercises(nb):
    """The notebook ends with its exercises (written questions aside), in registry order, three cells each:
    '## Exercise' markdown (saying that the cell is graded on its own), the student's cell (tag `exercise`,
    self-contained) defining the function as a placeholder: the instructor's solution in
    course/solutions with its answer stripped, and the checker's call."""
    exercises = [e for e in EXERCISES if e.notebook == nb.name[:2]]
    if not exercises:
        pytest.skip(f"no exercise is registered for stage {nb.name[:2]} in mmtrack.course.exercises")
    cs = [c for c in cells(nb) if not any(t.startswith(("written:", "written-question:"))  # written questions
                                          for t in c["metadata"].get("tags", []))]     # may sit among them
    tagged = [c for c in cs if EXERCISE_TAG in c["metadata"].get("tags", [])]
    assert tagged, f"{nb.name} lost its exercises: append the {exercises[0].function} cells (see docs/instructors.md)"
    ending = cs[len(cs) - 3 * len(exercises):]
    assert tagged == ending[1::3], f"exactly {len(exercises)} cells tagged 'exercise', each the second of its three"
    for exercise, (text, student, call) in zip(exercises, zip(ending[::3], ending[1::3], ending[2::3])):
        assert text["cell_type"] == "markdown" and "".join(text["source"]).startswith("## Exercise")
        assert "graded on its own" in "".join(text["source"])
        src = "".join(student["source"])
        assert src == strip_solution(solution_path(ROOT, exercise).read_text()).rstrip("\n"), (
            f"the exercise cell is {solution_path(ROOT, exercise).name} with its answer stripped"
        )
        (fn,) = [n for n in ast.parse(src).body if isinstance(n, ast.FunctionDef) and n.name == exercise.function]
        documented = isinstance(fn.body[0], ast.Expr) and isinstance(fn.body[0].value, ast.Constant)
        body = fn.body[1:] if documented else fn.body
        assert len(body) == 1 and isinstance(body[0], ast.Raise) and "NotImplementedError" in ast.unparse(body[0]), (
            "the committed exercise is a placeholder: docstring + raise NotImplementedError"
        )
        name = exercise.check.__name__
        want = f"from mmtrack.course.exercises import {name}\n\n{name}({exercise.function})"
        assert "".join(call["source"]).strip() == want
        namespace = {}
        exec(src, namespace)  # noqa: S102 - the notebook's own cell; self-contained: grading runs only the tagged cell
        assert exercise.check(namespace[exercise.function]).status == "not implemented"


@pytest.mark.parametrize("nb", [p for p in NOTEBOOKS if p.name[:2] < "07"], ids=lambda p: p.name)
def test_states_what_you_will_learn(nb):
    """The first markdown cell of a stage notebook lists its learning objectives: 'You will learn', 3-4 bullets."""
    text = "".join(cells(nb)[0]["source"])
    assert "You will learn" in text, f"{nb.name}: no 'You will learn' list in the first cell"
    after = text.split("You will learn", 1)[1].split("\n\n", 2)
    bullets = [line for line in "\n".join(after[:2]).splitlines() if line.lstrip().startswith(("- ", "* "))]
    assert 3 <= len(bullets) <= 4, f"{nb.name}: {len(bullets)} learning objectives, not 3-4"


def _resolves(dotted: str) -> bool:
    """`mmtrack.a.b.c` names a module, or an attribute chain of one."""
    import importlib

    parts = dotted.split(".")
    for split in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:split]))
        except ImportError:
            continue
        for name in parts[split:]:
            if not hasattr(obj, name):
                return False
            obj = getattr(obj, name)
        return True
    return False


@pytest.mark.parametrize("nb", NOTEBOOKS, ids=lambda p: p.name)
def test_every_code_path_a_notebook_mentions_exists(nb):
    """`mmtrack.x.y` names (text and code) import and resolve; `benchmarks/...`, `data/...`, `docs/...` files exist."""
    text = "\n".join("".join(c["source"]) for c in cells(nb))
    names = set(re.findall(r"\bmmtrack(?:\.[A-Za-z_]\w*)+", text))
    missing = sorted(n for n in names if not _resolves(n))
    assert not missing, f"{nb.name} names code that does not exist: {missing}"
    files = set(re.findall(r"\b(?:benchmarks|data|docs|course)/[\w./-]+\.(?:py|yaml|md)\b", text))
    assert not sorted(f for f in files if not (ROOT / f).is_file()), f"{nb.name}: missing files"
