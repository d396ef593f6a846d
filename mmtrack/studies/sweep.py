"""`mmtrack sweep`: one scenario over a grid of parameter values, each cell a full `mmtrack run` in its
own process, scheduled with Dask (`distributed`), gathered into one results table.

The grid (a YAML file, or the same mapping from Python):

    run: {until: 5.0, meshcat: false, ik_workers: 1}  # optional, for every cell; defaults: the task's
                                                     # whole horizon, no recording, the IK ahead in a
                                                     # second process (`mmtrack run --workers`); a run
                                                     # shorter than the horizon is judged on its span
    timeout_s: 900                                   # optional, per cell (default 3600 s)
    product:                                         # the cartesian product of these lists
      seed: [0, 1, 2]
      team.n_robots: [2, 3]
    cells:                                           # and/or explicit cells, one {path: value} each
      - {seed: 7, ik.max_iterations: 20}

The cells are the product's (last key fastest), then the explicit ones. A path names a scenario field
as the scenario's own errors do, by dots and list indices: `seed`, `team.n_robots`, `ik.max_iterations`,
`controller.kp_arm`, `obstacles[0].height`, `simulation.plant.time_step` (Drake's config structs). The
value replaces that key of the scenario file's YAML mapping (missing mappings are created), and every
cell's scenario is validated before anything runs, so a bad grid gets the scenario file's one-line
errors naming the grid entry: `grid.product.team.n_robots[1]: Input should be less than or equal to 6`.

The output folder DIR:

    sweep.json                    the base scenario and the run options (a rerun must match them)
    results.parquet, results.csv  one row per cell, rewritten atomically after every finished cell
    figures/success_vs_<path>.png, figures/robustness_vs_<path>.png
    cells/<name>/scenario.yaml    the cell's resolved scenario (`mmtrack run` it to reproduce the cell)
    cells/<name>/cell.json        its status, exit code, error, wall time, command and output's tail
    cells/<name>/output.txt       what `mmtrack run` printed
    cells/<name>/run/             the `mmtrack run` folder: summary.json, log.csv, figures/, ...

A cell's name is its parameters (sorted by path, sanitised) and a hash of them, so rerunning the same
command finds the finished cells (run/summary.json, not interrupted) and skips them; cells that
errored or timed out run again. The table's columns: `cell`; the swept paths (empty where a cell does
not set one); `status`: `ok` (exit 0: nothing failed), `failed` (exit 1: the run completed and its
summary says why), `error` (no summary: exit 2 for an infeasible variant, with its one-line error,
or a crash) or `timeout`; `exit_code`; `error`; `cell_time_s` (the cell's wall time, s); `run_dir`
(relative to DIR; empty without a run); `stl_verdict`: the task `satisfied`, `violated` or, on a
run shorter than the task's horizon that has not decided it yet, `undecided` (an `ok` cell is
`satisfied` or `undecided`); then every other key of summary.json (`seed`, a parameter and a key,
is one column). List and mapping values (`stl_conjuncts_executed`, `stl_robustness_interval`,
`failure_reasons`, `faults`, list parameters) are JSON strings.

Processes: a Dask worker runs one cell at a time (`threads_per_worker=1`), each as
`python -m mmtrack.app.cli run` in a session of its own, killed with its IK process on timeout. `mmtrack
run` solves the IK in a second process (`ik_workers: 1`), so one Dask worker per core is right.
Ctrl-C stops the running cells, keeps what finished (the table is up to date) and re-raises: the local
workers ignore SIGINT, so they live on to kill their cells (a worker dying mid-cell, or a sweep killed
otherwise, leaves its cell to finish on its own).
"""
from __future__ import annotations

import contextlib
import copy
import hashlib
import itertools
import json
import logging
import re
import shutil
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator, Mapping
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt
import pandas as pd
import yaml

from mmtrack.config.scenario import ScenarioError, read_yaml, scenario_from_dict, set_path, value_kind
from mmtrack.core.atomic import atomic_file
from mmtrack.core.processes import kill_session

DEFAULT_TIMEOUT_S = 3600.0  # s per cell: a paper run takes about a minute, so only a hung cell meets it
OUTPUT_TAIL_LINES = 20  # last lines of a cell's output kept in its cell.json (output_tail), where its error is read
STATUSES = ("ok", "failed", "error", "timeout")
FINISHED = STATUSES[:2]  # cells with a summary.json: a rerun skips them
GRID_KEYS = ("run", "timeout_s", "product", "cells")
ROW_KEYS = ("status", "exit_code", "error", "cell_time_s", "run_dir")  # after the cell's name and parameters
VERDICTS = ("satisfied", "undecided", "violated")  # summary.json's stl_verdict
_PATH = re.compile(r"[A-Za-z_]\w*(\[\d+\])*(\.[A-Za-z_]\w*(\[\d+\])*)*")


@dataclass(frozen=True)
class RunOptions:
    """`mmtrack run` options of every cell: simulate until `until` s (None: the task's horizon),
    record Meshcat (recording.html), solve the IK in a second process (1) or in the run's (0)."""

    until: float | None = None
    meshcat: bool = False
    ik_workers: int = 1

    def args(self) -> list[str]:
        """The options on `mmtrack run`'s command line."""
        until = [] if self.until is None else ["--until", repr(float(self.until))]
        return [*until, *([] if self.meshcat else ["--no-meshcat"]), "--workers", str(self.ik_workers), "--quiet"]


@dataclass(frozen=True)
class Cell:
    """One grid cell: its parameters (dotted path -> value) and its scenario's YAML mapping."""

    name: str
    params: dict[str, Any]
    scenario: dict[str, Any]


@dataclass(frozen=True)
class Grid:
    """A validated grid: the base scenario's YAML mapping, the cells in order, every swept path, the
    run options and the timeout per cell (s)."""

    base: dict[str, Any]
    cells: list[Cell]
    paths: list[str]
    run: RunOptions
    timeout_s: float


# ---------------------------------------------------------------- the grid


def load_grid(grid: str | Path | Mapping, scenario: str | Path) -> Grid:
    """Validate `grid` (a file or a mapping) against the scenario file and resolve every cell.
    Raises ScenarioError (one line naming the grid entry) before anything runs."""
    base = read_yaml(scenario)
    scenario_from_dict(base, source=str(scenario))
    data = read_yaml(grid, "grid") if isinstance(grid, (str, Path)) else grid
    if not isinstance(data, Mapping):
        raise ScenarioError("grid", f"must be a mapping with `product` and/or `cells`, got {value_kind(data)}")
    for key in data:
        if key not in GRID_KEYS:
            raise ScenarioError(f"grid.{key}", f"unknown key (a grid has {', '.join(GRID_KEYS)})")
    if not data.get("product") and not data.get("cells"):
        raise ScenarioError("grid", "no cells: give `product` (lists of values) and/or `cells`")
    run, timeout_s = _run_options(data.get("run")), _timeout(data.get("timeout_s", DEFAULT_TIMEOUT_S))
    cells, seen = [], {}
    for where, entry, params in _product(base, data.get("product")) + _explicit_cells(data.get("cells")):
        name = cell_name(params)
        if name in seen:
            raise ScenarioError(where, f"the same cell as {seen[name]} ({name})")
        seen[name] = where
        cells.append(Cell(name, params, _cell_scenario(base, params, where, entry)))
    paths = list(dict.fromkeys(path for c in cells for path in c.params))
    return Grid(base, cells, paths, run, timeout_s)


# Grid entries: (where, entry, params); entry(path, is_value) names the grid entry of a path (its key
# for an unknown path), or is None where an error concerns the combination (a product's cell).
_Entries = list[tuple[str, Callable[[str, bool], str] | None, dict[str, Any]]]


def _product(base: dict, product: Any) -> _Entries:
    """The product's cells, each of its values first validated on its own (the error names it)."""
    if product is None:
        return []
    if not isinstance(product, Mapping) or not product:
        raise ScenarioError("grid.product",
                            f"must be a mapping of scenario paths to lists of values, got {value_kind(product)}")
    lists = {}
    for path, values in product.items():
        key = f"grid.product.{path}"
        _check_path(path, key)
        if not isinstance(values, list) or not values:
            raise ScenarioError(key, f"must be a non-empty list of values, got {value_kind(values)}")
        lists[path] = [_plain(v, f"{key}[{i}]") for i, v in enumerate(values)]
        for i, value in enumerate(lists[path]):
            here = f"{key}[{i}]"
            _cell_scenario(base, {path: value}, here, lambda _, is_value, here=here, key=key: here if is_value else key)
    cells = [dict(zip(lists, combo)) for combo in itertools.product(*lists.values())]
    return [(f"grid.product: the cell {cell_name(params)}", None, params) for params in cells]


def _explicit_cells(cells: Any) -> _Entries:
    if cells is None:
        return []
    if not isinstance(cells, list) or not cells:
        raise ScenarioError("grid.cells",
                            f"must be a non-empty list of {{path: value}} mappings, got {value_kind(cells)}")
    out: _Entries = []
    for j, cell in enumerate(cells):
        where = f"grid.cells[{j}]"
        if not isinstance(cell, Mapping) or not cell:
            raise ScenarioError(where,
                                f"must be a non-empty mapping of scenario paths to values, got {value_kind(cell)}")
        for path in cell:
            _check_path(path, f"{where}.{path}")
        out.append((where, lambda p, _, where=where: f"{where}.{p}",
                    {path: _plain(v, f"{where}.{path}") for path, v in cell.items()}))
    return out


def _cell_scenario(base: dict, params: dict[str, Any], where: str, entry: Callable[[str, bool], str] | None) -> dict:
    """The base mapping with `params` set, validated as a scenario. An error about one path names its
    grid entry `entry(path, is_value)` with the scenario's reason; any other names `where`."""
    data = copy.deepcopy(base)
    for path, value in params.items():
        set_path(data, path, value, where if entry is None else entry(path, False))
    try:
        scenario_from_dict(data)
    except ScenarioError as e:
        reason = e.reason
        for p in [] if entry is None else params:
            if reason.startswith("unknown key") and (p == e.field or p.startswith((e.field + ".", e.field + "["))):
                raise ScenarioError(entry(p, False), reason if p == e.field else str(e)) from None
            if e.field == p or e.field.startswith((p + ".", p + "[")):
                raise ScenarioError(entry(p, True), reason if e.field == p else str(e)) from None
        raise ScenarioError(where, str(e)) from None
    return data


def _check_path(path: Any, where: str) -> None:
    if not isinstance(path, str) or not _PATH.fullmatch(path):
        raise ScenarioError(where, "not a scenario path (keys joined by dots, [i] for list entries: team.n_robots)")


def _plain(value: Any, where: str) -> Any:
    """The value as plain YAML/JSON data (tuples become lists; numpy scalars and arrays from Python)."""
    try:
        return json.loads(json.dumps(value, default=lambda o: o.tolist()))
    except (TypeError, ValueError, AttributeError):
        raise ScenarioError(where, f"{value!r} is not a plain value (number, string, bool, list or mapping)") from None


def _run_options(run: Any) -> RunOptions:
    if run is None:
        return RunOptions()
    if not isinstance(run, Mapping):
        raise ScenarioError("grid.run", f"must be a mapping of run options, got {value_kind(run)}")
    names = [f.name for f in fields(RunOptions)]
    for key in run:
        if key not in names:
            raise ScenarioError(f"grid.run.{key}", f"unknown key (run options are {', '.join(names)})")
    until, meshcat, ik_workers = run.get("until"), run.get("meshcat", False), run.get("ik_workers", 1)
    if until is not None and (not _is_number(until) or until <= 0):
        raise ScenarioError("grid.run.until", f"must be a positive number of seconds, got {until!r}")
    if not isinstance(meshcat, bool):
        raise ScenarioError("grid.run.meshcat", f"must be true or false, got {meshcat!r}")
    if ik_workers not in (0, 1) or isinstance(ik_workers, bool):
        raise ScenarioError("grid.run.ik_workers", f"must be 0 or 1, got {ik_workers!r}")
    return RunOptions(None if until is None else float(until), meshcat, ik_workers)


def _timeout(value: Any) -> float:
    if not _is_number(value) or value <= 0:
        raise ScenarioError("grid.timeout_s", f"must be a positive number of seconds, got {value!r}")
    return float(value)


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def cell_name(params: Mapping[str, Any]) -> str:
    """`path=value,...` sorted by path and sanitised for a folder name, then a hash of the values."""
    digest = hashlib.sha1(json.dumps(params, sort_keys=True).encode()).hexdigest()[:8]
    label = ",".join(f"{p}={v if isinstance(v, str) else json.dumps(v)}" for p, v in sorted(params.items()))
    return f"{re.sub(r'[^A-Za-z0-9._=,+-]+', '_', label)[:80]}-{digest}"


# ---------------------------------------------------------------- one cell (a Dask task)

_RUNNING: dict[int, subprocess.Popen] = {}
_RUNNING_LOCK = threading.Lock()


def run_cell(cell: Cell, cell_dir: Path, run: RunOptions, timeout_s: float) -> dict:
    """Run one cell as `python -m mmtrack.app.cli run` in a session of its own (killed with its children
    after `timeout_s`); write and return its record (cell.json). The cell's failures are its status."""
    cell_dir = Path(cell_dir)
    cell_dir.mkdir(parents=True, exist_ok=True)
    for stale in [cell_dir / "run", *cell_dir.glob(".run.*")]:  # an earlier attempt's, killed or interrupted
        shutil.rmtree(stale, ignore_errors=True)
    scenario_file = cell_dir / "scenario.yaml"
    scenario_file.write_text(yaml.safe_dump(cell.scenario, sort_keys=False))
    command = [sys.executable, "-m", "mmtrack.app.cli", "run", str(scenario_file), "--out", str(cell_dir / "run"),
               *run.args()]
    t0 = time.perf_counter()
    timed_out = False
    with open(cell_dir / "output.txt", "w") as output:
        proc = subprocess.Popen(command, stdin=subprocess.DEVNULL, stdout=output, stderr=subprocess.STDOUT,
                                start_new_session=True)
        with _RUNNING_LOCK:
            _RUNNING[proc.pid] = proc
        try:
            code = proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            timed_out = True
            kill_session(proc.pid)
            code = proc.wait()
        except BaseException:
            kill_session(proc.pid)
            raise
        finally:
            with _RUNNING_LOCK:
                _RUNNING.pop(proc.pid, None)
    tail = (cell_dir / "output.txt").read_text(errors="replace").splitlines()[-OUTPUT_TAIL_LINES:]
    status, error = _status(code, timed_out, finished(cell_dir / "run"), tail, timeout_s)
    record = {"cell": cell.name, "params": cell.params, "status": status, "exit_code": code, "error": error,
              "cell_time_s": round(time.perf_counter() - t0, 3), "command": command, "output_tail": tail}
    atomic_file(cell_dir / "cell.json", lambda p: p.write_text(json.dumps(record, indent=2) + "\n"))
    return record


def stop_cells() -> int:
    """Kill the cells running in this process (a Dask worker), with their IK processes, and wait for
    them to end; how many."""
    with _RUNNING_LOCK:
        procs = list(_RUNNING.values())
    for proc in procs:
        kill_session(proc.pid)
        proc.wait()
    return len(procs)


def finished(run_dir: Path) -> bool:
    """Did `mmtrack run` complete into `run_dir` (summary.json written, not interrupted)?"""
    summary = Path(run_dir) / "summary.json"
    return summary.is_file() and not json.loads(summary.read_text())["interrupted"]


def _status(code: int, timed_out: bool, has_summary: bool, tail: list[str], timeout_s: float) -> tuple[str, str | None]:
    if timed_out:
        return "timeout", f"timed out after {timeout_s:g} s"
    if has_summary and code in (0, 1):
        return "ok" if code == 0 else "failed", None
    last = next((line.strip() for line in reversed(tail) if line.strip()), "")
    if code == 2:
        return "error", last.removeprefix("mmtrack: error: ")
    what = f"killed by {signal.Signals(-code).name}" if code < 0 else f"exit code {code}"
    return "error", f"{what}: {last}" if last else what


# ---------------------------------------------------------------- the sweep


def run_sweep(scenario: str | Path, grid: str | Path | Mapping, out_dir: str | Path, workers: int | None = None,
              scheduler: str | None = None, progress: bool = True) -> pd.DataFrame:
    """Run every cell of `grid` on the scenario file into `out_dir` (see the module docstring) with
    `workers` local Dask workers (default 1) or the cluster at `scheduler` (tcp://HOST:8786); the
    results table. Bad input raises ScenarioError before anything runs. Ctrl-C stops the running
    cells, writes the table and figures of what finished, and re-raises KeyboardInterrupt."""
    if workers is not None and scheduler is not None:
        raise ScenarioError("--workers", "not used with --scheduler (the cluster's workers run the cells)")
    workers = 1 if workers is None else workers
    if workers < 1:
        raise ScenarioError("--workers", f"must be at least 1, got {workers}")
    out = Path(out_dir).resolve()  # absolute: a cluster's workers see the same paths (shared filesystem)
    spec = load_grid(grid, scenario)
    manifest = _manifest(out, spec)
    rows = {c.name: row for c in spec.cells if (row := _finished_row(out, c)) is not None}
    todo = [c for c in spec.cells if c.name not in rows]
    with dask_client(workers, scheduler) if todo else contextlib.nullcontext() as client:
        out.mkdir(parents=True, exist_ok=True)
        atomic_file(out / "sweep.json", lambda p: p.write_text(json.dumps(manifest, indent=2) + "\n"))
        bar = CellProgress(len(spec.cells), len(rows), enabled=progress)

        def done(cell: Cell, record: dict) -> None:
            rows[cell.name] = _row(out, cell, record)
            write_table(out, results_table(spec, rows))
            bar.update(record["status"])

        try:
            if todo:
                _run_cells(client, out, spec, todo, done)
        finally:
            bar.close()
            table = results_table(spec, rows)
            write_table(out, table)
            write_figures(table, spec.paths, out / "figures")
    return table


def _run_cells(client: Any, out: Path, spec: Grid, todo: list[Cell], done: Callable[[Cell, dict], None]) -> None:
    """Submit the cells to Dask in the grid's order and call `done(cell, record)` as each ends. On any
    exception (Ctrl-C, a lost scheduler) the queued cells are cancelled and the running ones killed."""
    from distributed import as_completed

    futures = {client.submit(run_cell, c, out / "cells" / c.name, spec.run, spec.timeout_s,
                             key=f"mmtrack-cell-{c.name}", pure=False, priority=-i): c for i, c in enumerate(todo)}
    try:
        for future in as_completed(futures, loop=client.loop):
            done(futures[future], _record(future))
    except BaseException:  # no cell may outlive the sweep
        client.cancel(list(futures))  # first, so that no queued cell starts
        with contextlib.suppress(Exception):  # best effort (the scheduler may be gone): the first error stands
            client.run(stop_cells)
        raise


@contextlib.contextmanager
def dask_client(workers: int, scheduler: str | None = None) -> Iterator[Any]:
    """A Dask client to the scheduler at `scheduler`, whose workers run the cells, or else to a
    LocalCluster of `workers` processes of one thread each, bound to 127.0.0.1, with no dashboard
    (its warnings, e.g. about a task cancelled by Ctrl-C, silenced)."""
    from distributed import Client, LocalCluster

    if scheduler is not None:
        try:
            client = Client(scheduler, timeout="10s", set_as_default=False)
        except (OSError, TimeoutError, ValueError) as e:
            raise ScenarioError("--scheduler", f"cannot connect to {scheduler}: {e}") from None
        with client:
            yield client
        return
    with _interrupt_ignored():
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                               dashboard_address=None, silence_logs=logging.ERROR)
    with cluster, Client(cluster, set_as_default=False) as client:
        yield client


@contextlib.contextmanager
def _interrupt_ignored() -> Iterator[None]:
    """SIGINT ignored while the LocalCluster spawns its workers, which inherit that: Ctrl-C then reaches
    only this process, which stops the cells itself (a worker killed mid-cell would orphan its cell)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


def _manifest(out: Path, spec: Grid) -> dict:
    """sweep.json's content (the base scenario and the run options), once `out` is checked to be new,
    or a sweep of the same ones (ScenarioError otherwise)."""
    manifest = json.loads(json.dumps({"scenario": spec.base, "run": asdict(spec.run)}))
    file = out / "sweep.json"
    if file.is_file():
        old = json.loads(file.read_text())
        for key, what in (("scenario", "another base scenario"), ("run", "other run options")):
            if old.get(key) != manifest[key]:
                raise ScenarioError("--out", f"{out} holds a sweep of {what}; "
                                    "resume with the same ones or choose another --out")
    elif out.exists() and any(out.iterdir()):
        raise ScenarioError("--out", f"{out} exists and is not a sweep folder (no sweep.json)")
    return manifest


def _record(future: Any) -> dict:
    try:
        return future.result()
    except Exception as e:  # noqa: BLE001 - Dask gave up on the task (its worker died): record it, run the others
        return {"status": "error", "exit_code": None, "error": f"{type(e).__name__}: {e}", "cell_time_s": None}


def _finished_row(out: Path, cell: Cell) -> dict | None:
    """The row of a cell finished by an earlier run of the sweep, or None."""
    record = out / "cells" / cell.name / "cell.json"
    if not (record.is_file() and finished(record.parent / "run")):
        return None
    record = json.loads(record.read_text())
    return _row(out, cell, record) if record["status"] in FINISHED else None


def _row(out: Path, cell: Cell, record: dict) -> dict:
    """The table's row of a cell: its parameters, its record, and its summary.json when it has one."""
    row = {"cell": cell.name, **{p: _flat(v) for p, v in cell.params.items()}}
    row |= {k: record[k] for k in ROW_KEYS[:-1]} | {"run_dir": None}
    if record["status"] in FINISHED:
        row["run_dir"] = f"cells/{cell.name}/run"
        summary = json.loads((out / row["run_dir"] / "summary.json").read_text())
        row |= {k: _flat(v) for k, v in summary.items()}
    return row


def _flat(value: Any) -> Any:
    return json.dumps(value) if isinstance(value, (list, dict)) else value


def results_table(spec: Grid, rows: Mapping[str, dict]) -> pd.DataFrame:
    """One row per cell with a result, in the grid's order; integer and bool columns stay so where
    cells lack them (pandas' nullable types), and a column of mixed kinds becomes JSON strings."""
    records = [rows[c.name] for c in spec.cells if c.name in rows]
    head = ["cell", *spec.paths, *ROW_KEYS, "stl_verdict"]
    columns = {}
    for column in dict.fromkeys([*head, *(k for r in records for k in r)]):
        values = [r.get(column) for r in records]
        kinds = {type(v) for v in values if v is not None}
        if len(kinds) > 1 and not kinds <= {int, float}:  # e.g. a parameter given as 1 and as "a"
            values, kinds = [None if v is None else json.dumps(v) for v in values], {str}
        columns[column] = pd.Series(values, dtype={int: "Int64", bool: "boolean"}.get(next(iter(kinds), None)
                                                                                      if len(kinds) == 1 else None))
    return pd.DataFrame(columns)


def write_table(out: Path, table: pd.DataFrame) -> None:
    """results.parquet and results.csv, each written beside and renamed into place."""
    atomic_file(out / "results.parquet", lambda p: table.to_parquet(p, index=False))
    atomic_file(out / "results.csv", lambda p: table.to_csv(p, index=False))



# ---------------------------------------------------------------- figures


def write_figures(table: pd.DataFrame, paths: list[str], folder: Path) -> list[Path]:
    """figures/success_vs_<path>.png and robustness_vs_<path>.png for each swept path."""
    if table.empty:
        return []
    folder.mkdir(parents=True, exist_ok=True)
    written = []
    for path in paths:
        stem = re.sub(r"[^\w.=-]+", "_", path)
        for kind, fig in (("success", fig_success(table, path)), ("robustness", fig_robustness(table, path))):
            written.append(folder / f"{kind}_vs_{stem}.png")
            fig.savefig(written[-1], dpi=110, bbox_inches="tight")
            plt.close(fig)
    return written


def _by_value(table: pd.DataFrame, path: str) -> list[tuple[Any, pd.DataFrame]]:
    """The cells that set `path`, grouped by its value (sorted; numbers before strings)."""
    cells = table[table[path].notna()]
    values = sorted(cells[path].unique(), key=lambda v: (isinstance(v, str), v))
    return [(v, cells[cells[path] == v]) for v in values]


def fig_success(table: pd.DataFrame, path: str) -> plt.Figure:
    """The share of cells that succeeded for each value of `path`: task satisfied with nothing else
    failed (green), and apart from them, nothing failed on a span too short to decide the task
    (`undecided`, grey); errors and timeouts count as not succeeded."""
    groups = _by_value(table, path)
    fig, ax = plt.subplots(figsize=(max(4.0, 1.0 + 0.8 * len(groups)), 3))

    def succeeded(g: pd.DataFrame, verdict: str) -> int:
        if "success" not in g or "stl_verdict" not in g:
            return 0
        return int((g["success"].eq(True) & g["stl_verdict"].eq(verdict)).sum())

    ok = [succeeded(g, "satisfied") for _, g in groups]
    open_ = [succeeded(g, "undecided") for _, g in groups]
    n = [len(g) for _, g in groups]
    x = range(len(groups))
    ax.bar(x, [k / m for k, m in zip(ok, n)], color="tab:green", label="task satisfied")
    ax.bar(x, [u / m for u, m in zip(open_, n)], bottom=[k / m for k, m in zip(ok, n)], color="tab:gray",
           label="undecided on the run's span")
    for i, (k, u, m) in enumerate(zip(ok, open_, n)):
        ax.annotate(f"{k}/{m}" + (f"\n+{u} undecided" if u else ""), (i, (k + u) / m), ha="center", va="bottom",
                    fontsize="small")
    ax.set_xticks(list(x), [str(v) for v, _ in groups])
    ax.set_ylim(0, 1.3 if any(open_) else 1.15)
    ax.set_xlabel(path)
    ax.set_ylabel("share of cells succeeded")
    ax.set_title(f"Success against {path}")
    if any(open_):
        ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize="small")
    return fig


def _partial_bounds(cells: pd.DataFrame) -> list[tuple[float | None, float | None, str]]:
    """(lower, upper, verdict) of the cells judged on a span shorter than the task's horizon (their
    `stl_robustness_interval`; None: unbounded)."""
    out = []
    for _, row in cells.iterrows():
        interval = row.get("stl_robustness_interval")
        if isinstance(interval, str) and pd.isna(row.get("stl_robustness_executed")) and json.loads(interval):
            out.append((*json.loads(interval), row["stl_verdict"]))
    return out


def fig_robustness(table: pd.DataFrame, path: str) -> plt.Figure:
    """The executed STL robustness of every cell against the value of `path`, with each value's mean;
    for a run shorter than the task's horizon, the bounds its span leaves on it (a bar coloured by
    its verdict, an arrow where unbounded)."""
    groups = _by_value(table, path)
    fig, ax = plt.subplots(figsize=(max(4.0, 1.0 + 0.8 * len(groups)), 3))
    rho = [pd.to_numeric(g.get("stl_robustness_executed", pd.Series(dtype=float)), errors="coerce").dropna()
           for _, g in groups]
    for i, r in enumerate(rho):
        ax.plot([i] * len(r), r, "o", color="tab:blue", alpha=0.6)
        if len(r):
            ax.plot([i - 0.25, i + 0.25], [r.mean()] * 2, color="k")
    partial = [_partial_bounds(g) for _, g in groups]
    known = [v for cells in partial for c in cells for v in c[:2] if v is not None] + [v for r in rho for v in r]
    lo, hi = min(known, default=-1.0), max(known, default=1.0)
    pad = max(0.1 * (hi - lo), 0.05)
    colours = {"satisfied": "tab:green", "violated": "tab:red", "undecided": "tab:gray"}
    labels = {}
    for i, cells in enumerate(partial):
        for j, (lower, upper, verdict) in enumerate(cells):
            xi, colour = i + 0.1 + 0.06 * j, colours[verdict]  # beside the exact values
            y0, y1 = lo - pad if lower is None else lower, hi + pad if upper is None else upper
            labels[verdict] = ax.plot([xi, xi], [y0, y1], color=colour, lw=2, alpha=0.7)[0]
            for y, unbounded, marker in ((y0, lower is None, "v"), (y1, upper is None, "^")):
                if unbounded:
                    ax.plot([xi], [y], marker, color=colour)
    if labels:
        ax.set_ylim(lo - 1.5 * pad, hi + 1.5 * pad)
        ax.legend(labels.values(), [f"bounds on a partial run: {v}" for v in labels], loc="upper left",
                  bbox_to_anchor=(1.02, 1.0), fontsize="small")
    elif not any(len(r) for r in rho):
        ax.text(0.5, 0.75, "no executed robustness", ha="center", va="center", transform=ax.transAxes)
    ax.axhline(0.0, color="tab:red", lw=0.8, ls="--")
    ax.set_xticks(range(len(groups)), [str(v) for v, _ in groups])
    ax.set_xlim(-0.5, len(groups) - 0.5)
    ax.set_xlabel(path)
    ax.set_ylabel("executed robustness of φ")
    ax.set_title(f"Executed robustness against {path}")
    return fig


# ---------------------------------------------------------------- progress


class CellProgress:
    """A tqdm bar over cells on a terminal; elsewhere (files, notebooks) a plain line every ~10 %,
    since tqdm redraws carriage-return frames even into files."""

    def __init__(self, total: int, done: int, enabled: bool = True, stream=None):
        from tqdm import tqdm

        self._stream = sys.stdout if stream is None else stream
        self._plain = enabled and not self._stream.isatty()
        self._bar = tqdm(total=total, initial=done, unit="cell", file=self._stream, dynamic_ncols=True,
                         disable=not enabled or self._plain)
        self._total, self._done, self._t0 = total, done, time.perf_counter()
        self._counts: dict[str, int] = {}
        self._next = done + max(1, round(total / 10))
        if self._plain and done:
            print(f"sweep: {done}/{total} cells finished earlier, skipped", file=self._stream, flush=True)

    def update(self, status: str) -> None:
        """One more cell, ended with `status`."""
        self._done += 1
        self._counts[status] = self._counts.get(status, 0) + 1
        counts = ", ".join(f"{k} {v}" for k, v in sorted(self._counts.items()))
        self._bar.set_postfix_str(counts, refresh=False)
        self._bar.update()
        if self._plain and (self._done >= self._next or self._done == self._total):
            self._next = self._done + max(1, round(self._total / 10))
            print(f"sweep: {self._done}/{self._total} cells ({counts}), {time.perf_counter() - self._t0:.0f} s",
                  file=self._stream, flush=True)

    def close(self) -> None:
        self._bar.close()
