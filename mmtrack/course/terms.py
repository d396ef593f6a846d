"""How each exercise and written question is graded, told to the student in the notebook, from the course file.

`grading_terms` renders an exercise's terms (points, time and memory limits, the graded-alone rule,
its hidden checks, what to submit where) and `written_terms` a written question's, from a course
file (`mmtrack.course.course_file`). They live in the notebook as a marked block at the end of the
exercise's markdown cell (the cell before its cell tagged `exercise`) and of the written question's
cell (tagged `written-question:<id>`), between `BEGIN` and `END` (HTML comments: not rendered).
`sync_notebook` rewrites those blocks: `mmtrack course sync-notebooks` for the repository's notebooks
(a test checks they match `course/course.yaml`), `mmtrack course build` for the notebooks it hands out
(the build's course file's terms), so the notebook cannot say other than the grader does.
"""
from __future__ import annotations

import re
from pathlib import Path

import nbformat

from mmtrack.course.course_file import Assignment, Course, Exercise, Written
from mmtrack.course.exercises.registry import EXERCISE_TAG
from mmtrack.course.grade import Limits, exercise_limits

BEGIN = ("<!-- BEGIN GRADING TERMS: written from the course file by `mmtrack course sync-notebooks`; "
         "edit the course file, not this block -->")
END = "<!-- END GRADING TERMS -->"
_BLOCK = re.compile(rf"\n*{re.escape(BEGIN)}.*?{re.escape(END)}\n*", re.DOTALL)
QUESTION_TAG, ANSWER_TAG = "written-question:", "written:"  # + the question's id
ANSWER_PLACEHOLDER = "*Your answer here.*"  # the committed answer cell: a student who keeps it has not answered
SHOWN = {"hidden": "their results stay hidden (their points count)",
         "after_due_date": "their results are shown after the due date",
         "after_published": "their results are shown once the grades are published",
         "visible": "their results are shown at once"}


class SyncError(ValueError):
    """A notebook whose cells do not fit the course file (message: `<notebook>: <reason>`)."""


def _points(points: float) -> str:
    return f"{points:g} point" + ("" if points == 1 else "s")


def grading_terms(assignment: Assignment, ex: Exercise) -> str:
    """The markdown that tells the student how the exercise `ex` of `assignment` is graded."""
    limits = exercise_limits(ex, Limits(assignment.settings.timeout_s, assignment.settings.memory_mb))
    shown = SHOWN[assignment.settings.hidden_visibility]
    if ex.hidden_checks:
        hidden = (f"grading adds {ex.hidden_checks} checks you do not see here, on other inputs than the checker "
                  "below (another random stream, and your own seed if the course grades with per-student "
                  f"seeds): write the function, not answers to these inputs; {shown}.")
    else:
        hidden = "none: the checker below runs the whole grade."
    return "\n".join([
        f"**How this exercise is graded** (assignment `{assignment.name}`):",
        "",
        f"- **{_points(ex.points)}**, partial credit: the share of its checks passed, the checker's and the hidden "
        "ones alike.",
        f"- **The cell below is graded on its own**: only it (tagged `{EXERCISE_TAG}`) runs at grading, without "
        "the rest of the notebook: define or import everything your function needs inside it, imports too.",
        f"- **Limits**: {limits.timeout_s:g} s and {limits.memory_mb} MB of memory for grading it; past them, this "
        "exercise gets no points (the others are graded apart).",
        f"- **Hidden checks**: {hidden}",
        f"- **Submit** this notebook, `{assignment.notebook}`, to the assignment `{assignment.name}`, "
        f"the cell's tag `{EXERCISE_TAG}` kept.",
    ])


def written_terms(assignment: Assignment | None, notebook: str, question: Written | str) -> str:
    """The markdown that tells the student how a written question is graded (`assignment` None, or `question`
    only an id: not graded by the course file)."""
    qid = question if isinstance(question, str) else question.id
    if assignment is None or isinstance(question, str):
        graded = "not graded in this course (the course file gives it no points)"
        where = f"this notebook, `{notebook}`"
    else:
        graded = f"**{_points(question.points)}**, graded by hand"
        where = f"this notebook, `{notebook}`, to the assignment `{assignment.name}`"
    return (f"**Written answer**, {graded}: write it in the markdown cell below (tagged `{ANSWER_TAG}{qid}`, "
            f"keep the tag), in place of \"{ANSWER_PLACEHOLDER}\". Submit {where}; the answer is collected for "
            "manual grading.")


def with_terms(source: str, terms: str) -> str:
    """`source` (a markdown cell's) with its terms block replaced by `terms`, or `terms` appended."""
    return f"{without_terms(source)}\n\n{BEGIN}\n{terms}\n{END}"


def without_terms(source: str) -> str:
    """`source` without its terms block."""
    return _BLOCK.sub("\n\n", source).strip()


def defines(code: str, function: str) -> bool:
    """Whether the code defines `function` at its top level."""
    return re.search(rf"^def {function}\b", code, re.MULTILINE) is not None


def tagged(notebook: nbformat.NotebookNode, prefix: str) -> dict[str, list[nbformat.NotebookNode]]:
    """id -> the notebook's cells tagged `<prefix><id>`, in order."""
    cells: dict[str, list[nbformat.NotebookNode]] = {}
    for cell in notebook.cells:
        for tag in cell.metadata.get("tags", []):
            if tag.startswith(prefix):
                cells.setdefault(tag.removeprefix(prefix), []).append(cell)
    return cells


def _exercise_text(notebook: nbformat.NotebookNode, name: str, function: str) -> nbformat.NotebookNode:
    """The markdown cell that sets the exercise asking for `function`: the cell before its tagged cell."""
    index = [i for i, c in enumerate(notebook.cells)
             if EXERCISE_TAG in c.metadata.get("tags", []) and defines(c.source, function)]
    if len(index) != 1:
        raise SyncError(f"{name}: {len(index)} cells tagged `{EXERCISE_TAG}` define `{function}`, not one")
    text = notebook.cells[index[0] - 1] if index[0] else None
    if text is None or text.cell_type != "markdown":
        raise SyncError(f"{name}: the cell before the one defining `{function}` is not its markdown")
    return text


def sync_notebook(notebook: nbformat.NotebookNode, name: str, course: Course) -> None:
    """Write the course's terms into the notebook (file name `name`) in place: each exercise of its
    assignments, each written question it asks; an exercise the course does not grade loses its terms."""
    assignments = course.of_notebook(name)
    graded = []
    for a in assignments:
        for ex in a.exercises:
            text = _exercise_text(notebook, name, ex.function)
            text.source = with_terms(text.source, grading_terms(a, ex))
            graded.append(text)
    for text, cell in zip(notebook.cells, notebook.cells[1:]):
        if EXERCISE_TAG in cell.metadata.get("tags", []) and all(text is not g for g in graded):
            text.source = without_terms(text.source)
    registered = {q.id: (a, q) for a in assignments for q in a.written}
    questions, answers = tagged(notebook, QUESTION_TAG), tagged(notebook, ANSWER_TAG)
    for qid in sorted(registered.keys() | questions.keys()):
        if len(questions.get(qid, [])) != 1 or qid not in answers:
            raise SyncError(f"{name}: written question {qid!r} needs one markdown cell tagged `{QUESTION_TAG}{qid}` "
                            f"and its answer cell tagged `{ANSWER_TAG}{qid}` after it")
        a, q = registered.get(qid, (None, qid))
        questions[qid][0].source = with_terms(questions[qid][0].source, written_terms(a, name, q))


def sync_notebooks(course: Course, folder: Path, check: bool = False) -> list[Path]:
    """The notebooks in `folder` whose terms differ from the course file's; rewritten unless `check`."""
    changed = []
    for path in sorted(Path(folder).glob("*.ipynb")):
        notebook = nbformat.read(path, as_version=4)
        before = nbformat.writes(notebook)
        sync_notebook(notebook, path.name, course)
        if nbformat.writes(notebook) != before:
            changed.append(path)
            if not check:
                nbformat.write(notebook, path)
    return changed


__all__ = ["ANSWER_PLACEHOLDER", "ANSWER_TAG", "QUESTION_TAG", "SyncError", "grading_terms",
           "sync_notebook", "sync_notebooks", "with_terms", "without_terms", "written_terms"]
