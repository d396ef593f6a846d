"""What every checker shares: its result (`CheckResult`), the report it fills, and the helpers
that call the student's function and turn a wrong answer into plain words.

A checker is `@checker("what it is")` on a body `(fn, report, rng) -> None`: it calls the student
through `call_student` and `student_array`, then `report.close(what, got, want, hint=...)` for each
behaviour; `mistake_hint` names a typical mistake when the student's output matches it.
"""
from __future__ import annotations

import html
import math
from dataclasses import dataclass
from typing import Any, Callable, Literal

import numpy as np

Status = Literal["passed", "failed", "not implemented"]
MAX_MESSAGES = 5


@dataclass(frozen=True)
class CheckResult:
    """Outcome of a checker: `passed`, and plain-language `messages` saying what is wrong."""

    exercise: str
    status: Status
    messages: tuple[str, ...] = ()
    checks: int = 0  # behaviours tested

    @property
    def passed(self) -> bool:
        return self.status == "passed"

    def __bool__(self) -> bool:
        return self.passed

    def headline(self) -> str:
        if self.status == "passed":
            return f"PASSED: {self.exercise} ({self.checks} checks)"
        if self.status == "not implemented":
            return f"NOT IMPLEMENTED YET: {self.exercise}"
        return f"NOT YET RIGHT: {self.exercise}"

    def __str__(self) -> str:
        return "\n".join([self.headline(), *(f"  - {m}" for m in self.messages)])

    __repr__ = __str__

    def _repr_html_(self) -> str:
        colour = {"passed": "#1a7f37", "failed": "#cf222e", "not implemented": "#9a6700"}[self.status]
        items = "".join(f"<li>{html.escape(m)}</li>" for m in self.messages)
        return (
            f'<div class="mmtrack-check" data-status="{self.status}" style="border-left:4px solid {colour};'
            f'padding:4px 10px"><b style="color:{colour}">{html.escape(self.headline())}</b>'
            f"{f'<ul>{items}</ul>' if items else ''}</div>"
        )


class NotImplementedYet(Exception):
    """The student's function is still the placeholder."""


class Stop(Exception):
    """A failure after which further checks make no sense (message in args[0])."""


class Report:
    """Collects failure messages (at most MAX_MESSAGES, no repeats) and counts checks."""

    def __init__(self) -> None:
        self.messages: list[str] = []
        self.checks = 0
        self.more = 0

    def fail(self, message: str) -> None:
        if message in self.messages:
            return
        if len(self.messages) < MAX_MESSAGES:
            self.messages.append(message)
        else:
            self.more += 1

    def close(self, what: str, got: Any, want: Any, tol: float = 1e-8, hint: str | None = None) -> bool:
        """Check got == want (relative/absolute tolerance tol); on a miss, say so in words."""
        self.checks += 1
        if np.allclose(got, want, rtol=tol, atol=tol, equal_nan=False):
            return True
        message = f"{what} should be {fmt(want)} but your function gives {fmt(got)}"
        self.fail(f"{message} ({hint})" if hint else message)
        return False

    def result(self, exercise: str) -> CheckResult:
        messages = self.messages + ([f"... and {self.more} more problems"] if self.more else [])
        return CheckResult(exercise, "failed" if messages else "passed", tuple(messages), self.checks)


def fmt(x: Any) -> str:
    """Numbers with 4 significant digits; arrays compactly."""
    a = np.asarray(x, dtype=float)
    if a.ndim == 0:
        return f"{float(a):.4g}"
    return np.array2string(a, precision=4, separator=", ", suppress_small=True, max_line_width=10**6).replace("\n", "")


def call_student(fn: Callable, args: tuple, described: str) -> Any:
    """fn(*args); NotImplementedError means 'not written yet', other exceptions become a message."""
    try:
        return fn(*args)
    except NotImplementedError:
        raise NotImplementedYet from None
    except Exception as e:  # noqa: BLE001 - any mistake in student code is feedback, not a crash
        raise Stop(f"your function raised {type(e).__name__}: {e} (called with {described})") from None


def student_array(value: Any, shape: tuple[int, ...], described: str) -> np.ndarray:
    """The student's return value as a float array of `shape`, or a message saying why not."""
    if value is None:
        raise Stop(f"your function returned None for {described}: did you forget `return`?")
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise Stop(f"your function returned {type(value).__name__}, not numbers, for {described}") from None
    if shape == () and a.size == 1:
        a = a.reshape(())
    if a.shape != shape:
        if a.size == math.prod(shape) and a.ndim == len(shape) and shape == a.shape[::-1]:
            raise Stop(f"your function returned shape {a.shape}; expected {shape} (transposed?) for {described}")
        raise Stop(f"your function returned shape {a.shape}; expected {shape} for {described}")
    if not np.all(np.isfinite(a)):
        raise Stop(f"your function returned a NaN or infinity for {described}")
    return a


def mistake_hint(got: np.ndarray, variants: dict[str, np.ndarray], tol: float = 1e-6) -> str | None:
    """The explanation of the first known mistake whose output matches `got`."""
    for hint, value in variants.items():
        if np.shape(value) == np.shape(got) and np.allclose(got, value, rtol=tol, atol=tol):
            return hint
    return None


def checker(exercise: str) -> Callable:
    """Turn `body(fn, report, rng)` into `check(fn, seed=0) -> CheckResult` that never raises
    on a wrong answer."""

    def decorate(body: Callable[[Callable, Report, np.random.Generator], None]) -> Callable[..., CheckResult]:
        def check(fn: Callable, seed: int = 0) -> CheckResult:
            if not callable(fn):
                return CheckResult(exercise, "failed", (f"expected a function, got {type(fn).__name__}",))
            report = Report()
            try:
                body(fn, report, np.random.default_rng(seed))
            except NotImplementedYet:
                return CheckResult(
                    exercise, "not implemented", ("replace `raise NotImplementedError` with your code, then run this cell again",)
                )
            except Stop as stop:
                report.fail(str(stop))
            return report.result(exercise)

        for attr in ("__module__", "__name__", "__qualname__", "__doc__"):  # help(): check(fn, seed) + body's doc
            setattr(check, attr, getattr(body, attr))
        return check

    return decorate
