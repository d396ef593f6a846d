"""The closed loop of the paper's Section 4: online IK at a slow rate, PD + gravity compensation at
the plant's rate, a zero-order hold in between, on the discrete Drake plant with the bushing grasp.

    plan (x_od(t), b_des(t))  ->  IK every 1/rate s  ->  q_des[k] (held)  ->  eq_passage:control  ->  plant

The IK is the paper's eq_passage:ik. Its inputs at t_k are the plan at t_k and its own previous
solution (the warm start); it never reads the simulated state. So the IK for the next updates can
run in a second process, ahead of the physics, on the machine's second core, and give exactly the
values a sequential run gives (`IKPipeline(workers=1)`; `workers=0` solves in-process).
The object moves only because the arms push it through the grasp: nothing is kinematic.

Everything a run changes lives in the Drake context: the held target and the record of IK updates
(`IKUpdate`), the contact record (`ContactMonitor`) and the loggers' samples. One `ClosedLoop`
diagram can therefore be simulated from any number of contexts (fresh, cloned, one after the
other): each run gets its own, correct result.

The scenario's `perturbations` (`mmtrack.sim.perturbations`) enter the station, and the IK's timing
here: an update applied a latency late, or dropped (`IKUpdate`).

Faults a run survives, each recorded as a `Fault` in its IK log: an IK update whose solve raises
holds the previous target; an IK worker process that dies or hangs is replaced (`IKPipeline`).
"""
from __future__ import annotations

import math
import multiprocessing as mp
import queue
import signal
import sys
import threading
import time
from dataclasses import dataclass, field, replace

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import Meshcat
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator, SimulatorConfig
from pydrake.systems.framework import BasicVector, Context, Diagram, DiagramBuilder, LeafSystem, State
from pydrake.systems.primitives import LogVectorOutput, VectorLogSink

from mmtrack.config.scenario import Scenario
from mmtrack.model.initial import initial_configuration
from mmtrack.model.team import Team
from mmtrack.online.ik import IKRecord, OnlineIK
from mmtrack.planning.references import PlanSamples
from mmtrack.sim.contacts import ContactMonitor, ContactRecord
from mmtrack.sim.perturbations import Perturbations
from mmtrack.sim.station import Station, make_station

# A recording keeps at most this many frames (10 per second on short runs): the HTML stays a few MB.
MAX_RECORDING_FRAMES = 600
# IK worker processes an `IKPipeline` replaces after faults before it solves in its own process.
MAX_WORKER_RESTARTS = 3
_READY = "ready"  # a worker's first message: its IK is built
_POLL_S = 0.1  # s between checks on a worker that has not answered yet


@dataclass(frozen=True)
class Fault:
    """A fault a run survived: its `kind` (ik_solve_raised, ik_worker_exited, ik_worker_hung,
    meshcat_unavailable, physics_diverged: the plant's solver failed and the run stopped), what happened
    at simulated time `t_s` (s; None: before the simulation)
    and what the run did about it (`action`)."""

    kind: str
    what: str
    t_s: float | None
    action: str

    def __str__(self) -> str:
        when = "" if self.t_s is None else f"t = {self.t_s:g} s: "
        return f"{when}{self.what}; {self.action}"


@dataclass(frozen=True, eq=False)
class IKStep:
    """One IK update: its index k, time t = k / ik.rate_hz (s), the held target q_des (N n_q,
    robot-major paper order; read-only once an `IKPipeline` hands it out) and the solve's record
    (None for k = 0, the initial configuration); `fault` when the solve raised (q_des is then the
    previous target, the record flagged); `dropped` when the update was lost on its way to the hold
    (`perturbations.timing.ik_drop_probability`: the hold kept the previous target)."""

    k: int
    t: float
    q_des: np.ndarray
    record: IKRecord | None = None
    fault: Fault | None = None
    dropped: bool = False


@dataclass(frozen=True, eq=False)
class IKLog:
    """The IK updates of one run, k = 0, 1, ... in order, and the wall time (s) the simulation
    waited for them: `IKUpdate`'s abstract state. Immutable, so contexts and their clones share it
    (an update stores a new log)."""

    steps: tuple[IKStep, ...]
    wait_s: float = 0.0
    faults: tuple[Fault, ...] = ()  # in the order they happened

    def __deepcopy__(self, memo) -> IKLog:
        return self

    def then(self, step: IKStep, wait_s: float, faults: tuple[Fault, ...] = ()) -> IKLog:
        """This log with `step` appended, `wait_s` (s) more waiting and `faults` more faults."""
        return IKLog(self.steps + (step,), self.wait_s + wait_s, self.faults + faults)


def _held_record(t_k: float, q_prev: np.ndarray, reason: str, wall_time: float) -> IKRecord:
    """The flagged record of an update that holds q_prev without a solution (its figures NaN)."""
    nan = math.nan
    unknown = ("cost_posture", "cost_object", "cost_collision", "cost_self", "min_distance", "min_self_distance",
               "object_error", "grasp_error_p", "grasp_error_R")
    return IKRecord(t=t_k, q_des=q_prev, p_WO=np.full(3, nan), rpy_WO=np.full(3, nan), collision_active=False,
                    solver_info=-1, iterations=0, evaluations=0, wall_time=wall_time, success=False, reason=reason,
                    **dict.fromkeys(unknown, nan))


def solve_step(solver: OnlineIK, plan: PlanSamples, k: int, q_prev: np.ndarray) -> IKStep:
    """IK update k: eq_passage:ik at t_k = k / ik.rate_hz on the plan at t_k, warm-started from q_prev
    (N n_q,). A solve that raises holds q_prev: a flagged record and the step's `fault`."""
    t_k = k / solver.scenario.ik.rate_hz
    x_od, b_ref, yaw_ref = plan.at(t_k)
    t0 = time.perf_counter()
    try:
        if not all(np.isfinite(v).all() for v in (x_od, b_ref, yaw_ref, q_prev)):
            # Drake aborts the process on a NaN bound or position: refuse before it sees one.
            raise ValueError("the plan or the warm start is not finite")
        b_ref_prev = plan.at((k - 1) / solver.scenario.ik.rate_hz)[1]
        rec = solver.solve(t_k, x_od, b_ref, yaw_ref, q_prev, b_ref_prev=b_ref_prev)
    except Exception as e:  # noqa: BLE001 - any failure of one update is survived the same way
        reason = f"{type(e).__name__}: {e}"
        q_held = np.array(q_prev, float)
        return IKStep(k, t_k, q_held, _held_record(t_k, q_held, reason, time.perf_counter() - t0),
                      Fault("ik_solve_raised", f"IK update {k} raised {reason}", t_k, "held the previous target"))
    return IKStep(k, t_k, np.asarray(rec.q_des, float), rec)


def _worker(scenario: Scenario, plan: PlanSamples, q0: np.ndarray, start: int, q_prev: np.ndarray, stop: int,
            results) -> None:
    """An IK worker process: `_READY` once its IK is built, then the updates k = start..stop-1 in
    order, the first warm-started from q_prev, each next one from the previous target."""
    try:
        solver = OnlineIK(scenario, q0)
        results.put(_READY)
        for k in range(start, stop):
            step = solve_step(solver, plan, k, q_prev)
            q_prev = step.q_des
            results.put(step)
    except BaseException as e:  # noqa: BLE001 - report any failure, so the simulation stops with the reason
        results.put(RuntimeError(f"IK worker failed: {type(e).__name__}: {e}"))


class IKPipeline:
    """The IK updates of one plan. Step k (1 <= k < n_steps) is a function of (k, q_prev) only, q_prev
    the previous target (the IK never reads the simulated state); `initial` is step 0, the
    consistent initial configuration q0.

    Every step handed out is kept by (k, q_prev): asking again (a second run of the same diagram,
    a cloned context) returns the very same step. With workers=1 a separate process solves ahead
    along one chain, k, k+1, ... each from the one before (at most `lookahead` steps ahead); a
    request off that chain (another k, or a q_prev other than the last target handed out) restarts
    the process from that request, so requests in any order, from any number of contexts, get the
    steps a sequential run from them gives. With workers=0 each new step is solved in this
    process. Values agree across processes to round-off (~1e-15: SNOPT's floating point depends
    on what the process ran before); along one chain, in one process, they repeat to the bit.
    Safe to call from several threads (one request at a time). Once closed, it answers only the
    steps it kept and refuses new ones.

    A worker that exits, or hangs (no answer within `ik.worker_timeout_s` s once ready, or not ready
    within `ik.worker_start_timeout_s` s of its start), is killed and replaced by a new one on the
    chain from the request it failed: the previous target stays the warm start, so the steps are
    those of a run without the fault (to round-off across processes). After MAX_WORKER_RESTARTS
    replacements the pipeline solves in this process instead. Each is a `Fault` of the request
    (`answer`).
    """

    def __init__(self, scenario: Scenario, plan: PlanSamples, q0: np.ndarray, n_steps: int,
                 workers: int = 1, lookahead: int = 4):
        q0 = np.array(q0, float)
        q0.setflags(write=False)
        self.initial = IKStep(0, 0.0, q0)
        self.n_steps = n_steps
        self.rate_hz = scenario.ik.rate_hz
        self._scenario, self._plan, self._workers, self._lookahead = scenario, plan, workers, lookahead
        self._kept: dict[tuple[int, bytes], IKStep] = {}
        self._lock = threading.Lock()
        self._closed = False
        self._solver: OnlineIK | None = None  # workers=0
        self._proc = self._results = None  # workers=1: the process and its queue
        self._chain: tuple[int, bytes] | None = None  # the request the process's next result answers
        self._started = self._ready = None  # perf_counter times (s) the process started and was ready
        self._restarts = 0
        if workers > 0 and n_steps > 1:
            self._start(1, q0)

    @property
    def worker_pid(self) -> int | None:
        """The IK worker process's id, None without one (workers=0, closed)."""
        return None if self._proc is None else self._proc.pid

    def get(self, k: int, q_prev: np.ndarray) -> IKStep:
        """Step k (1 <= k < n_steps) warm-started from the previous target q_prev (N n_q,), blocking
        until it is solved."""
        return self.answer(k, q_prev)[0]

    def answer(self, k: int, q_prev: np.ndarray) -> tuple[IKStep, tuple[Fault, ...]]:
        """`get`'s step and the faults of this request: the workers replaced while it waited, then
        the step's own (its solve raised)."""
        if not 1 <= k < self.n_steps:
            raise ValueError(f"IK step {k} (t = {k / self.rate_hz:g} s) is outside this pipeline's steps "
                             f"1..{self.n_steps - 1}: build the closed loop for a longer span")
        q_prev = np.asarray(q_prev, float)
        key = (k, q_prev.tobytes())
        faults: list[Fault] = []
        with self._lock:
            step = self._kept.get(key)
            if step is None:
                if self._closed:
                    raise RuntimeError(f"IK step {k}: the pipeline is closed")
                step = self._solve_here(k, q_prev) if self._workers == 0 else self._receive(k, q_prev, faults)
                step.q_des.setflags(write=False)
                self._kept[key] = step
        return step, (*faults, *(() if step.fault is None else (step.fault,)))

    def _solve_here(self, k: int, q_prev: np.ndarray) -> IKStep:
        if self._solver is None:
            self._solver = OnlineIK(self._scenario, self.initial.q_des)
        return solve_step(self._solver, self._plan, k, q_prev)

    def _start(self, k: int, q_prev: np.ndarray) -> None:
        """(Re)start the process on the chain k, k+1, ..., from q_prev."""
        self._stop()
        ctx = mp.get_context("spawn")
        self._results = ctx.Queue(maxsize=self._lookahead)
        self._proc = ctx.Process(target=_worker, daemon=True, args=(
            self._scenario, self._plan, self.initial.q_des, k, q_prev, self.n_steps, self._results))
        self._proc.start()
        self._chain = (k, q_prev.tobytes())
        self._started, self._ready = time.perf_counter(), None

    def _receive(self, k: int, q_prev: np.ndarray, faults: list[Fault]) -> IKStep:
        """Step k from the worker (started on this request if it is off its chain); a worker that
        fails is replaced, or the step solved here, and `faults` says so."""
        while True:
            if self._chain != (k, q_prev.tobytes()):
                self._start(k, q_prev)
            self._chain = None  # until the result is in: a failure restarts the chain on the next request
            item = self._wait(k)
            if isinstance(item, IKStep):
                self._chain = (k + 1, np.asarray(item.q_des, float).tobytes())
                return item
            self._stop()
            replace = self._restarts < MAX_WORKER_RESTARTS
            action = (f"a new IK worker solves on from update {k}, warm-started from the previous target" if replace
                      else f"the IK solved in the run's process from update {k} on "
                           f"({MAX_WORKER_RESTARTS} workers replaced before)")
            faults.append(Fault(*item, k / self.rate_hz, action))
            print(f"mmtrack: warning: {faults[-1]}", file=sys.stderr, flush=True)
            if not replace:
                self._workers = 0
                return self._solve_here(k, q_prev)
            self._restarts += 1

    def _wait(self, k: int) -> IKStep | tuple[str, str]:
        """The worker's next step, or (fault kind, what happened) once it has exited or hung. A step's
        message (~1 KB) is below PIPE_BUF, written at once: a worker killed or stopped leaves whole
        messages in the queue, never part of one that the read would wait on for ever."""
        p = self._scenario.ik
        t0 = time.perf_counter()
        while True:
            try:
                item = self._results.get(timeout=_POLL_S)
            except queue.Empty:
                now = time.perf_counter()
                if not self._proc.is_alive():
                    code = self._proc.exitcode
                    how = f"killed by {signal.Signals(-code).name}" if code < 0 else f"exit code {code}"
                    return "ik_worker_exited", f"the IK worker process ended ({how}) before answering update {k}"
                if self._ready is not None and now - max(t0, self._ready) > p.worker_timeout_s:
                    return "ik_worker_hung", f"the IK worker did not answer update {k} within {p.worker_timeout_s:g} s"
                if self._ready is None and now - self._started > p.worker_start_timeout_s:
                    return "ik_worker_hung", f"the IK worker was not ready within {p.worker_start_timeout_s:g} s"
                continue
            if isinstance(item, str):  # _READY
                self._ready = time.perf_counter()
            elif isinstance(item, Exception):
                raise item
            else:
                return item

    def _stop(self) -> None:
        """Kill the process (it keeps nothing: a stopped or busy one ends at once) and drop its queue."""
        if self._proc is not None:
            self._proc.kill()
            self._proc.join()
        self._proc = self._results = self._chain = None

    def close(self) -> None:
        with self._lock:
            self._closed = True
            self._stop()

    def __enter__(self) -> IKPipeline:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class IKUpdate(LeafSystem):
    """The IK at the pipeline's rate, its state in the context:

    - discrete q_des (N n_q,), the held target: the zero-order hold that feeds eq_passage:control
      between updates (output `q_des`; q0 in a fresh context);
    - abstract `IKLog`, the updates so far (step 0, the initial configuration, in a fresh context).

    At t_k = k / rate the unrestricted update asks the pipeline for step k warm-started from the
    previous step's target (the IK's own chain: the log's last step) and appends it to the log; at
    t_k + d (d the latency, `perturbations.timing.ik_latency_ms`, 0 by default) the discrete update
    copies step k's target into q_des, unless the step was dropped (the previous target is then held).
    Drake's Simulator applies unrestricted updates before discrete ones at the same time, and the
    plant's own discrete update simultaneous with the hold still sees the previous target: target k
    acts from the first plant step after t_k + d. The plant's step need not divide the IK period (nor
    the latency): the hold then switches between plant steps, and the zero-order hold the plant sees
    switches at its first step after t_k + d, up to one plant step later. The discrete update refuses
    to run (RuntimeError) when the log has no step k, i.e. when the unrestricted one did not run first.
    """

    def __init__(self, pipeline: IKPipeline, perturbations: Perturbations | None = None):
        super().__init__()
        self._pipeline = pipeline
        self._rate = pipeline.rate_hz
        self._latency = 0.0 if perturbations is None else perturbations.latency_s
        self._dropped = (lambda k: False) if perturbations is None else perturbations.dropped
        state = self.DeclareDiscreteState(BasicVector(pipeline.initial.q_des))
        self._log = self.DeclareAbstractState(AbstractValue.Make(IKLog((pipeline.initial,))))
        period = 1.0 / self._rate
        self.DeclarePeriodicUnrestrictedUpdateEvent(period, period, self._solve)
        self.DeclarePeriodicDiscreteUpdateEvent(period, period + self._latency, self._hold)
        self.q_des_port = self.DeclareStateOutputPort("q_des", state)

    def log(self, context: Context) -> IKLog:
        """The IK updates in `context` (this system's context, e.g. `GetMyContextFromRoot`)."""
        return context.get_abstract_state(self._log).get_value()

    def _k(self, t: float) -> int:
        return int(round(t * self._rate))

    def _solve(self, context: Context, state: State) -> None:
        log = self.log(context)
        k = self._k(context.get_time())
        t0 = time.perf_counter()
        step, faults = self._pipeline.answer(k, log.steps[-1].q_des)
        wait = time.perf_counter() - t0
        if self._dropped(k):
            step = replace(step, dropped=True)
        state.get_mutable_abstract_state(self._log).set_value(log.then(step, wait, faults))

    def _hold(self, context: Context, discrete_state) -> None:
        k, steps = self._k(context.get_time() - self._latency), self.log(context).steps
        if k >= len(steps) or steps[k].k != k:
            raise RuntimeError(f"IKUpdate at t = {context.get_time():g} s: the log ends at step {steps[-1].k}, not {k} "
                               "or later (the update's unrestricted event must run first)")
        if not steps[k].dropped:
            discrete_state.get_mutable_vector().SetFromVector(steps[k].q_des)


@dataclass
class ClosedLoopResult:
    """What a closed-loop simulation logged: plant states at `t`, the applied actuation at the IK
    rate, every IK update, every forbidden contact at every physics step and the faults survived."""

    station: Station  # the simulated world
    t: np.ndarray  # (T,) s
    x: np.ndarray  # (T, nq + nv) plant states
    actuation_t: np.ndarray  # (A,) s, every 1 / ik.rate_hz
    actuation: np.ndarray  # (A, n_actuators) N or N*m the plant applied over the step before, effort limits included
    ik_steps: list[IKStep]
    contacts: ContactRecord
    wall_time_s: float
    ik_wait_s: float
    interrupted: bool
    faults: list[Fault] = field(default_factory=list)  # in the order they happened

    @property
    def team(self) -> Team:
        return self.station.team

    @property
    def sim_time_s(self) -> float:
        return float(self.t[-1]) if len(self.t) else 0.0

    def perturbation_report(self) -> dict:
        """summary.json's `perturbations`: the section as applied and what this run got over its span
        (`Perturbations.report`)."""
        solved = [s for s in self.ik_steps if s.k > 0]
        return self.station.perturbations.report(self.sim_time_s, [s.k for s in solved if s.dropped], len(solved))


@dataclass
class ClosedLoop:
    """The closed-loop diagram (station <- IK, contact monitor, state and actuation loggers) and
    handles to its systems. A run's state, records and logs live in a context of `diagram`."""

    diagram: Diagram
    station: Station
    ik: IKUpdate
    monitor: ContactMonitor
    state_logger: VectorLogSink
    actuation_logger: VectorLogSink
    simulator_config: SimulatorConfig
    meshcat: Meshcat | None = None

    def result(self, context: Context, wall_time_s: float = 0.0, interrupted: bool = False,
               stopped: Fault | None = None) -> ClosedLoopResult:
        """What the run in `context` (the diagram's) logged up to its current time (`stopped`: the fault that
        ended it early, after the IK's; logged states past a non-finite one are left out)."""
        log, u = self.state_logger.FindLog(context), self.actuation_logger.FindLog(context)
        ik = self.ik.log(self.ik.GetMyContextFromRoot(context))
        contacts = self.monitor.record(self.monitor.GetMyContextFromRoot(context))
        t, x = log.sample_times().copy(), log.data().T.copy()
        bad = np.flatnonzero(~np.isfinite(x).all(axis=1))
        if bad.size:
            t, x = t[: bad[0]], x[: bad[0]]
        return ClosedLoopResult(self.station, t, x, u.sample_times().copy(), u.data().T.copy(), list(ik.steps),
                                contacts, wall_time_s, ik.wait_s, interrupted,
                                [*ik.faults, *(() if stopped is None else (stopped,))])

    def run(self, until: float, context: Context | None = None, progress=None) -> ClosedLoopResult:
        """Simulate from `context` (the diagram's, at its time; default a fresh one at the config's
        `start_time`) up to `until` s, advancing to every multiple of 0.1 s on the way, and return
        the run's result. Ctrl-C stops it cleanly and returns what was logged (`interrupted`); so does a
        failure of the plant's solver (a `physics_diverged` fault: the run is judged on its span). With
        a `meshcat`, records the run. The scenario's model error is set in the context first
        (`Station.apply_model_error`).

        `progress(t_sim, wall_s, last_ik_step)` is called every simulated 0.1 s.
        """
        sim = Simulator(self.diagram)
        ApplySimulatorConfig(self.simulator_config, sim)  # sets the fresh context's time: before reset_context
        if context is not None:
            sim.reset_context(context)
        self.station.apply_model_error(sim.get_mutable_context())
        start = sim.get_context().get_time()
        if self.meshcat is not None:
            self.meshcat.StartRecording(frames_per_second=min(10.0, MAX_RECORDING_FRAMES / max(until - start, 1e-9)))
        sim.Initialize()
        ik_context = self.ik.GetMyContextFromRoot(sim.get_context())
        interrupted, stopped = False, None
        t0 = time.perf_counter()
        try:
            for t in np.append(np.arange(0.1, until - 1e-9, 0.1), until):
                if t <= start:
                    continue
                sim.AdvanceTo(float(t))
                if progress is not None:
                    progress(float(t), time.perf_counter() - t0, self.ik.log(ik_context).steps[-1])
        except KeyboardInterrupt:
            interrupted = True
        except RuntimeError as e:  # Drake's solver gave up (e.g. SAP's NaN Hessian): stop, keep what was logged
            stopped = Fault("physics_diverged", f"the plant's solver failed: {str(e).strip().split('. ')[0]}",
                            round(sim.get_context().get_time(), 4), "the run stopped there, judged on what it logged")
            print(f"mmtrack: warning: {stopped}", file=sys.stderr, flush=True)
        wall = time.perf_counter() - t0
        if self.meshcat is not None:
            self.meshcat.StopRecording()
            self.meshcat.PublishRecording()
        return self.result(sim.get_context(), wall, interrupted, stopped)


def build_closed_loop(scenario: Scenario, pipeline: IKPipeline, meshcat: Meshcat | None = None,
                      log_period: float = 0.02) -> ClosedLoop:
    """The multi-rate diagram, the station (plant <- eq_passage:control, built at the pipeline's
    initial configuration) <- IK (every 1/rate s, held), with the contact monitor and loggers of
    the state (every `log_period` s) and of the applied actuation (every IK period)."""
    builder = DiagramBuilder()
    station = builder.AddSystem(make_station(scenario, pipeline.initial.q_des, meshcat=meshcat))
    ik = builder.AddSystem(IKUpdate(pipeline, station.perturbations))
    builder.Connect(ik.q_des_port, station.GetInputPort("q_des"))
    monitor = builder.AddSystem(ContactMonitor(station.team))
    builder.Connect(station.GetOutputPort("contact_results"), monitor.contact_results_port)
    state_logger = LogVectorOutput(station.GetOutputPort("state"), builder, log_period)
    actuation_logger = LogVectorOutput(station.GetOutputPort("actuation"), builder, 1.0 / pipeline.rate_hz)
    return ClosedLoop(builder.Build(), station, ik, monitor, state_logger, actuation_logger,
                      scenario.simulation.simulator, meshcat)


def closed_loop_steps(scenario: Scenario, until: float | None = None) -> tuple[float, int]:
    """The span (s) of a closed-loop run up to `until` (default and at most the task horizon) and
    its number of IK steps (k = 0 included)."""
    T = float(scenario.task.horizon if until is None else min(until, scenario.task.horizon))
    return T, int(np.floor(T * scenario.ik.rate_hz + 1e-9)) + 1


def simulate_closed_loop(scenario: Scenario, plan: PlanSamples, until: float | None = None,
                         meshcat=None, workers: int = 1, progress=None,
                         log_period: float = 0.02, q0: np.ndarray | None = None) -> ClosedLoopResult:
    """Build the closed loop (`build_closed_loop`) and run it (`ClosedLoop.run`) from the consistent
    initial configuration `q0` (default `team.initial_configuration(scenario)`) up to `until` s
    (default: the task horizon), the IK solved ahead in a second process (workers=1) or in this
    one (workers=0). Differential bases start on the plan's first headings (`initial_configuration`).
    """
    T, n_steps = closed_loop_steps(scenario, until)
    q0 = initial_configuration(scenario, plan.yaw[0]) if q0 is None else np.asarray(q0, float)
    with IKPipeline(scenario, plan, q0, n_steps, workers=workers) as pipeline:
        return build_closed_loop(scenario, pipeline, meshcat, log_period).run(T, progress=progress)
