"""`mmtrack course collect-written`: the written answers of each student, one HTML page each, for grading by hand.

A written question is two markdown cells of a notebook: the question, tagged `written-question:<id>`,
and the student's answer after it, tagged `written:<id>` (`mmtrack.course.terms`); the course file
gives it its points (`assignments.NAME.written.<id>`). For each student (a notebook, or a folder of
notebooks, named as `mmtrack grade` names them) the collector writes `DIR/<student>.html`: every
question with the student's answer, rendered from markdown (raw HTML escaped, so an answer cannot
script the grader's page; math left as its LaTeX source: the page loads nothing), the missing ones said
so; and `DIR/index.html`, a table of every student. An answer is missing when its cell is gone, empty
or still the placeholder.
"""
from __future__ import annotations

import html
from dataclasses import dataclass
from pathlib import Path

import mistune  # nbconvert's markdown renderer
import nbformat

from mmtrack.course.course_file import Assignment, Course
from mmtrack.course.submission import submission_files
from mmtrack.course.terms import ANSWER_PLACEHOLDER, ANSWER_TAG, QUESTION_TAG, tagged, without_terms

# Raw HTML in a notebook's markdown is escaped: a student's answer cannot script the grader's page. Math
# stays as the student typed it, `$...$` (nothing typesets it: the page loads nothing).
_MARKDOWN = mistune.create_markdown(escape=True, plugins=["math", "table", "strikethrough"])
_MARKDOWN.renderer.register("inline_math", lambda _, text: f'<span class="math">${html.escape(text)}$</span>')
_MARKDOWN.renderer.register("block_math", lambda _, text: f'<div class="math">$${html.escape(text)}$$</div>\n')
STYLE = ("body{font-family:sans-serif;max-width:50em;margin:2em auto;line-height:1.4}"
         ".question{background:#f4f4f4;padding:.5em 1em}.answer{border-left:4px solid #36c;padding:0 1em}"
         ".missing{color:#b00;font-weight:bold}.math{font-family:monospace}table{border-collapse:collapse}"
         "td,th{border:1px solid #ccc;padding:.2em .6em}")


@dataclass(frozen=True)
class Answer:
    """One written question of a student's notebook: the question's and the answer's markdown (None: missing)."""

    id: str
    notebook: str
    question: str
    answer: str | None
    points: float | None  # from the course file; None: not registered there


@dataclass(frozen=True)
class StudentWritten:
    """A student's written answers, and what could not be read."""

    student: str
    answers: tuple[Answer, ...]
    notes: tuple[str, ...] = ()

    @property
    def missing(self) -> list[str]:
        return [a.id for a in self.answers if a.answer is None]


def _answer(cells: list[nbformat.NotebookNode]) -> str | None:
    text = "\n\n".join(c.source.strip() for c in cells if c.cell_type == "markdown").strip()
    return None if text in ("", ANSWER_PLACEHOLDER) else text


def notebook_answers(path: Path, points: dict[str, float]) -> list[Answer]:
    """The written questions of the notebook at `path` and its answers (`points`: id -> the course's points)."""
    notebook = nbformat.read(path, as_version=4)
    questions, answers = tagged(notebook, QUESTION_TAG), tagged(notebook, ANSWER_TAG)
    return [Answer(qid, path.name, without_terms(cells[0].source), _answer(answers.get(qid, [])), points.get(qid))
            for qid, cells in questions.items()]


def collect_student(path: Path, student: str, expected: Assignment | None, course: Course) -> StudentWritten:
    """A student's written answers (a notebook, or the notebooks under a folder); every question of
    `expected` (an assignment) that none of them asks is missing."""
    points = {q.id: q.points for a in course.assignments for q in a.written}
    answers: list[Answer] = []
    notes = []
    for file in [p for p in submission_files(path) if p.suffix == ".ipynb"]:
        try:
            answers += notebook_answers(file, points)
        except Exception as e:  # noqa: BLE001 - a student's unreadable file is a note on their page
            notes.append(f"{file.name}: the notebook cannot be read ({type(e).__name__}: {e})")
    for q in expected.written if expected is not None else ():
        if q.id not in {a.id for a in answers}:
            answers.append(Answer(q.id, expected.notebook, f"(the question `{q.id}` of {expected.notebook}: its cell "
                                  f"tagged `{QUESTION_TAG}{q.id}` is not in the submission)", None, q.points))
    return StudentWritten(student, tuple(answers), tuple(notes))


def _page(title: str, body: str) -> str:
    return (f"<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>{html.escape(title)}</title>"
            f"<style>{STYLE}</style></head>\n<body>\n{body}\n</body></html>\n")


def student_page(s: StudentWritten) -> str:
    """The student's page: each question, then the answer (or that it is missing)."""
    parts = [f"<h1>{html.escape(s.student)}: written answers</h1>"]
    parts += [f"<p class=\"missing\">{html.escape(n)}</p>" for n in s.notes]
    for a in s.answers:
        worth = "" if a.points is None else f" ({a.points:g} points)"
        parts.append(f"<h2 id=\"{a.id}\">{html.escape(a.id)}{worth} <small>{html.escape(a.notebook)}</small></h2>")
        parts.append(f"<div class=\"question\">{_MARKDOWN(a.question)}</div>")
        answer = ("<p class=\"missing\">No answer.</p>" if a.answer is None else _MARKDOWN(a.answer))
        parts.append(f"<div class=\"answer\">{answer}</div>")
    if not s.answers:
        parts.append("<p class=\"missing\">No written question in this submission.</p>")
    return _page(f"{s.student}: written answers", "\n".join(parts))


def index_page(students: list[StudentWritten]) -> str:
    """The table of every student: their page, how many questions they answered, which are missing."""
    rows = "".join(
        f"<tr><td><a href=\"{html.escape(s.student)}.html\">{html.escape(s.student)}</a></td>"
        f"<td>{len(s.answers) - len(s.missing)} of {len(s.answers)}</td>"
        f"<td>{html.escape(', '.join(s.missing + list(s.notes)))}</td></tr>" for s in students)
    return _page("Written answers", "<h1>Written answers</h1>\n<table><tr><th>student</th><th>answered</th>"
                 f"<th>missing</th></tr>{rows}</table>")


def write_written(students: list[StudentWritten], out: Path, force: bool = False) -> None:
    """`out/<student>.html` for each student and `out/index.html`, written atomically."""
    from mmtrack.core.atomic import atomic_dir

    with atomic_dir(out, "replace" if force else "error") as tmp:
        for s in students:
            (tmp / f"{s.student}.html").write_text(student_page(s))
        (tmp / "index.html").write_text(index_page(students))
