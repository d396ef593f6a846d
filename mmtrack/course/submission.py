"""What a submission asks to have graded: a .py file's code, or the code of a notebook's cells
tagged `exercise` (read with nbformat, IPython's magics and shell lines turned into Python by
IPython's own `TransformerManager`), and the exercises whose functions it names."""
from __future__ import annotations

import re
from pathlib import Path

from mmtrack.course.exercises.registry import EXERCISE_TAG, EXERCISES, Exercise

SUFFIXES = (".ipynb", ".py")


class SubmissionError(Exception):
    """A file that cannot be graded as it is: feedback for the student, not an error of the grader."""


def submission_files(path: Path) -> list[Path]:
    """A submission's files: the file itself, or the notebooks and .py files under a directory
    (hidden ones, e.g. .ipynb_checkpoints, left out)."""
    if path.is_file():
        return [path]
    return sorted(p for p in path.rglob("*") if p.suffix in SUFFIXES and p.is_file()
                  and not any(part.startswith(".") for part in p.relative_to(path).parts))


def student_id(path: Path) -> str:
    """The student a SUBMISSION is: a file's stem, a directory's name."""
    return path.stem if path.is_file() else path.resolve().name


def graded_source(path: Path) -> str:
    """The code graded for `path`: a .py file whole; a notebook's tagged cells, magics converted."""
    import nbformat  # with IPython, seconds to import: only when there is a notebook to read
    from IPython.core.inputtransformer2 import TransformerManager

    if path.suffix == ".py":
        return path.read_text()
    try:
        notebook = nbformat.read(path, as_version=4)
    except Exception as e:  # noqa: BLE001 - whatever is wrong with the student's file is feedback
        raise SubmissionError(f"the notebook cannot be read ({type(e).__name__}: {e})") from None
    cells = [c.source for c in notebook.cells if c.cell_type == "code" and EXERCISE_TAG in c.metadata.get("tags", [])]
    if not cells:
        raise SubmissionError(f"it has no cell tagged `{EXERCISE_TAG}`, and only that cell is graded "
                              "(was its tag removed?)")
    transformer = TransformerManager()
    return "\n\n".join(transformer.transform_cell(source) for source in cells)


def attempted(source: str, among: tuple[Exercise, ...] = EXERCISES) -> list[Exercise]:
    """The exercises (of `among`: an assignment's, by default the course's) whose function the code names."""
    return [e for e in among if re.search(rf"\b{e.function}\b", source)]
