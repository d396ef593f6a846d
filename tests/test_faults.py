"""Faults a run survives, each injected for real: the IK worker process killed (SIGKILL) or hung
(SIGSTOP, with a short `ik.worker_timeout_s`) at a chosen step, an IK update whose solve raises (a
plan that is not finite there), and a Meshcat whose port is taken. The run goes on, records each
in `faults`, and is judged as usual. A plant whose solver fails ends the run, judged on its span."""
from __future__ import annotations

import dataclasses
import json
import os
import signal
import socket
import subprocess
import sys

import numpy as np
import pytest
import yaml

from mmtrack.config.scenario import read_yaml
from mmtrack.evaluation.judge import judge
from mmtrack.model.initial import initial_configuration
from mmtrack.planning.plan import plan_offline
from mmtrack.sim.closed_loop import MAX_WORKER_RESTARTS, IKPipeline, build_closed_loop, closed_loop_steps

SPAN = 1.5  # s simulated
FAULT_AT = 0.6  # s: the fault is injected once the simulation is there (found at the update awaited then, or later)


@pytest.fixture(scope="module")
def samples(quick):
    return plan_offline(quick).samples()


@pytest.fixture(scope="module")
def undisturbed(quick, samples):
    """The IK steps of a run without a fault (the worker in a second process)."""
    _, n_steps = closed_loop_steps(quick, SPAN)
    with IKPipeline(quick, samples, initial_configuration(quick), n_steps, workers=1) as pipeline:
        return build_closed_loop(quick, pipeline).run(SPAN).ik_steps


def run_with(scenario, samples, inject):
    """A SPAN s run whose progress callback calls inject(pipeline) once at FAULT_AT s; (result, the
    worker's pid then)."""
    _, n_steps = closed_loop_steps(scenario, SPAN)
    hit = []

    def progress(t_sim, wall_s, last_step):
        if t_sim >= FAULT_AT - 1e-9 and not hit:
            hit.append(pipeline.worker_pid)
            inject(pipeline)

    with IKPipeline(scenario, samples, initial_configuration(scenario), n_steps, workers=1) as pipeline:
        result = build_closed_loop(scenario, pipeline).run(SPAN, progress=progress)
        assert pipeline.worker_pid not in (None, hit[0])  # a new worker took over
    return result, hit[0]


def assert_steps_as_undisturbed(steps, undisturbed):
    """The same updates, successful, with targets equal to a run without the fault to round-off
    (the new worker is another process, warm-started from the same previous target)."""
    assert [s.k for s in steps] == [s.k for s in undisturbed] == list(range(int(SPAN * 10)))
    assert all(s.record.success for s in steps[1:])
    np.testing.assert_allclose(np.array([s.q_des for s in steps]), np.array([s.q_des for s in undisturbed]),
                               rtol=0, atol=1e-9)


def test_a_killed_worker_is_replaced_from_the_last_target(quick, samples, undisturbed):
    result, pid = run_with(quick, samples, lambda p: os.kill(p.worker_pid, signal.SIGKILL))
    (fault,) = result.faults
    assert fault.kind == "ik_worker_exited" and "killed by SIGKILL" in fault.what
    assert FAULT_AT <= fault.t_s < SPAN and fault.action.startswith("a new IK worker solves on from update")
    assert_steps_as_undisturbed(result.ik_steps, undisturbed)
    with pytest.raises(ProcessLookupError):  # reaped
        os.kill(pid, 0)


def test_a_hung_worker_is_replaced_after_its_timeout(quick, samples, undisturbed):
    scenario = dataclasses.replace(quick, ik=dataclasses.replace(quick.ik, worker_timeout_s=1.0))
    result, pid = run_with(scenario, samples, lambda p: os.kill(p.worker_pid, signal.SIGSTOP))
    (fault,) = result.faults
    assert fault.kind == "ik_worker_hung" and "did not answer update" in fault.what and "within 1 s" in fault.what
    assert FAULT_AT <= fault.t_s < SPAN
    assert result.ik_wait_s > 1.0  # it waited out the timeout
    assert_steps_as_undisturbed(result.ik_steps, undisturbed)
    with pytest.raises(ProcessLookupError):  # the stopped process was killed, not left behind
        os.kill(pid, 0)


def test_workers_that_never_get_ready_leave_the_ik_to_the_run_process(quick, samples):
    """Every new worker misses a start timeout too short for it: after MAX_WORKER_RESTARTS
    replacements the run's process solves, the steps those of a run with workers=0."""
    scenario = dataclasses.replace(quick, ik=dataclasses.replace(quick.ik, worker_start_timeout_s=0.05))
    span, n_steps = closed_loop_steps(scenario, 0.5)
    q0 = initial_configuration(scenario)
    with IKPipeline(scenario, samples, q0, n_steps, workers=1) as pipeline:
        result = build_closed_loop(scenario, pipeline).run(span)
        assert pipeline.worker_pid is None
    assert [f.kind for f in result.faults] == ["ik_worker_hung"] * (MAX_WORKER_RESTARTS + 1)
    assert all(f.t_s == 0.1 and "not ready within 0.05 s" in f.what for f in result.faults)
    assert all(f.action.startswith("a new IK worker") for f in result.faults[:-1])
    assert result.faults[-1].action.startswith("the IK solved in the run's process from update 1 on")
    with IKPipeline(scenario, samples, q0, n_steps, workers=0) as here:
        expected = build_closed_loop(scenario, here).run(span).ik_steps
    np.testing.assert_allclose(np.array([s.q_des for s in result.ik_steps]), np.array([s.q_des for s in expected]),
                               rtol=0, atol=1e-9)


@pytest.mark.parametrize("workers", [0, 1])
def test_a_solve_that_raises_holds_the_previous_target(quick, samples, workers):
    """The plan's sample at 0.5 s is NaN: the updates that read it raise (Drake would abort the
    process on a NaN bound), hold the previous target, and the IK recovers on the next one."""
    broken = dataclasses.replace(samples, p_WO=samples.p_WO.copy())
    broken.p_WO[int(np.argmin(np.abs(samples.t - 0.5)))] = np.nan
    span, n_steps = closed_loop_steps(quick, 1.0)
    with IKPipeline(quick, broken, initial_configuration(quick), n_steps, workers=workers) as pipeline:
        result = build_closed_loop(quick, pipeline).run(span)
    steps = result.ik_steps
    assert [s.k for s in steps] == list(range(10))  # the update at 1 s would be the next span's
    held = [k for k in range(1, 10) if not np.isfinite(broken.at(k / quick.ik.rate_hz)[0]).all()]
    assert 5 in held and held[-1] < 9
    for k in held:
        assert not steps[k].record.success and "not finite" in steps[k].record.reason
        np.testing.assert_array_equal(steps[k].q_des, steps[k - 1].q_des)
    assert all(steps[k].record.success for k in range(1, 10) if k not in held)
    assert [(f.kind, f.t_s, f.action) for f in result.faults] == [
        ("ik_solve_raised", k / quick.ik.rate_hz, "held the previous target") for k in held]
    execution = judge(quick, samples, result).execution  # judged as usual, against the real plan
    assert execution.ik_failures == len(held) and execution.sim_time_s == pytest.approx(span)
    assert [f["kind"] for f in execution.faults] == ["ik_solve_raised"] * len(held)
    assert execution.min_obstacle_distance_m > 0 and execution.contacts["count"] == 0


def cli_run(args, **kwargs):
    return subprocess.Popen([sys.executable, "-m", "mmtrack.app.cli", "run", "quick", *args], text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, **kwargs)


def children(pid: int) -> list[int]:
    out = []
    for stat in os.listdir("/proc"):
        if stat.isdigit():
            try:
                with open(f"/proc/{stat}/stat") as f:
                    fields = f.read().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid:
                out.append(int(stat))
    return out


def test_killing_the_worker_six_seconds_into_a_run(tmp_path):
    """The reported failure: `mmtrack run`, its IK worker killed at 6 s simulated, ends ok with the
    fault in summary.json."""
    out = tmp_path / "run"
    run = cli_run(["--until", "10", "--no-meshcat", "--out", str(out)])  # not a terminal: a line every 1 s
    killed, lines = None, []
    for line in run.stderr:  # the progress
        lines.append(line)
        if line.startswith("simulated 6.0/10.0 s"):
            (killed,) = [c for c in children(run.pid) if "spawn_main" in open(f"/proc/{c}/cmdline").read()]
            os.kill(killed, signal.SIGKILL)
    stderr = "".join(lines)
    assert run.wait() == 0 and killed is not None, run.stdout.read() + stderr
    s = json.loads((out / "summary.json").read_text())
    (fault,) = s["faults"]
    assert fault["kind"] == "ik_worker_exited" and 6.0 <= fault["t_s"] <= 10.0
    assert s["ik_solves"] == 99 and s["ik_failures"] == 0  # updates at 0.1 .. 9.9 s, none flagged
    assert s["stl_verdict"] == "undecided" and s["contacts"]["count"] == 0
    (warning,) = [line for line in stderr.splitlines() if "warning" in line]
    assert warning == f"mmtrack: warning: t = {fault['t_s']:g} s: {fault['what']}; {fault['action']}"


def test_a_meshcat_port_taken_does_not_stop_the_run(tmp_path):
    with socket.socket() as taken:
        taken.bind(("localhost", 0))
        taken.listen()
        port = taken.getsockname()[1]
        run = cli_run(["--until", "1", "--quiet", "--out", str(tmp_path / "run")],
                      env={**os.environ, "MMTRACK_MESHCAT_PORT": str(port)})
        stdout, stderr = run.communicate()
    assert run.returncode == 0, stdout + stderr
    (warning,) = [line for line in stderr.splitlines() if "warning" in line]
    assert warning.startswith("mmtrack: warning: Meshcat could not start (") and "as --no-meshcat" in warning
    s = json.loads((tmp_path / "run" / "summary.json").read_text())
    (fault,) = s["faults"]
    assert fault["kind"] == "meshcat_unavailable" and fault["t_s"] is None
    assert not (tmp_path / "run" / "recording.html").exists() and s["sim_time_s"] == 1.0


def test_a_diverging_plant_stops_the_run_which_is_judged_on_its_span(tmp_path):
    """A band-limited push of 20 kN on every base blows SAP up within half a second ("The Hessian of the
    momentum cost ... is NaN"): the run stops there, writes its summary and exits 1 naming it."""
    data = read_yaml("quick")
    data["perturbations"] = {"seed": 1, "input_disturbance": {"kind": "band_limited", "base_xy": 20000.0,
                                                              "bandwidth_hz": 5.0}}
    scenario = tmp_path / "diverging.yaml"
    scenario.write_text(yaml.safe_dump(data))
    run = subprocess.run([sys.executable, "-m", "mmtrack.app.cli", "run", str(scenario), "--until", "3",
                          "--no-meshcat", "--quiet", "--out", str(tmp_path / "run")], capture_output=True, text=True)
    assert run.returncode == 1, run.stdout + run.stderr
    assert "Traceback" not in run.stderr
    s = json.loads((tmp_path / "run" / "summary.json").read_text())
    (fault,) = [f for f in s["faults"] if f["kind"] == "physics_diverged"]
    assert 0 < fault["t_s"] < 3 and fault["what"].startswith("the plant's solver failed: ")
    assert s["sim_time_s"] <= fault["t_s"] and not s["success"]
    assert any(r.startswith(f"the physics diverged at t = {fault['t_s']:g} s") for r in s["failure_reasons"])
