"""Speed of the simulated cell: a full Type A insertion episode against bare ``mj_step`` on the same model.

    .venv/bin/python -m benchmarks.bench_sim [--repeats N] [--line A] [--json] [--profile] [--mj-stages]
    liveline bench sim [--repeats N] [--line A] [--json]

The episode is the aligned straight push (condition x = z = 0, roll 0) from the entrance to the sleeve end:
for Type A 79 mm at 0.01 m/s, about 8 200 control steps of 1 ms, headless (no pacing). Each repeat times

* ``episode``: ``Episode.step`` until the ``inserted`` event — physics plus both impedance controllers,
  reference, D/A and encoder quantisation, the F/T sensor chain, the observation and the event checks;
* ``bare``: the same number of ``mj_step`` calls on the same model from the same initial state, replaying
  the valve commands recorded from the episode (so the physics does exactly the same work).

The two are interleaved in slices of ``SLICE_STEPS`` steps within every repeat so that machine load affects
both alike. Reported: medians over the repeats, steps/s, real-time factor (simulated s per wall s) and the
overhead of the episode over bare stepping; on a shared machine also the median and best of the per-repeat
ratios (``paired_overhead_median``, ``best_*``) and the same figures from this thread's CPU time (``cpu_*``),
which leave out the time other processes held the core.
Targets (one core): real-time factor >= 5, overhead <= 25 %. Output is one JSON document on stdout.

``--profile`` adds ``profile``: the same interleaved repeats once more with every stage of ``Episode.step``
wrapped in a timer — ``reference``, ``controller`` (both impedance controllers), ``physics`` (``mj_step``
inside the episode), ``ft_sensor`` (clamp wrench + sensor chain; in this tree one compiled call that also
computes the readout and checks the state), ``observation`` (events, ``Observation``; the readout too in
older trees) and ``other`` (the rest of the step) — as µs per step, medians over the repeats, next
to ``bare_mj_step`` from the bare slices of the same repeats. The timers' own cost is measured on a no-op
and taken out, so the stages add up to the un-instrumented step only roughly (about ±1 µs).

``--mj-stages`` adds ``mj_stages``: where ``mj_step`` itself spends its time, from MuJoCo's own stage timers
(``data.timer[mjtTimer.*]``, wall clock inside the C library, so the Python around it does not count), as µs
per step averaged over every step of a workload, with the mean ``solver_niter`` (Newton iterations), ``ncon``
(contacts) and ``nefc`` (constraint rows) per step. Workloads, for line A, the stiffest and the softest
catalog line (by EI): ``probe_take`` — probe case 1 (x+, z+, roll +) recorded by the scripted operator over
all its takes; ``insertion`` — the uncorrected push from paper condition 3 to its event (at most 10 s).
``position`` contains kinematics, inertia, collision (= broad + narrow phase) and make-constraint;
``forward`` contains position, velocity, actuation and the constraint solve.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

import mujoco
import numpy as np

import sim.episode
from sim.catalog import get_line
from sim.conditions import InitialCondition
from sim.episode import Command, Episode
from sim.errors import InvalidParameterError, SimError

TARGETS = {"real_time_factor_min": 5.0, "overhead_max": 0.25}
#: ``mj_step`` itself: the bare replay calls this even while the episode's stages are wrapped in timers.
_MJ_STEP = mujoco.mj_step
STAGES = ("reference", "controller", "physics", "ft_sensor", "observation")
#: MuJoCo's stage timers reported by ``--mj-stages`` (name in the JSON -> ``mjtTimer``).
MJ_TIMERS = {
    "step": mujoco.mjtTimer.mjTIMER_STEP,
    "forward": mujoco.mjtTimer.mjTIMER_FORWARD,
    "position": mujoco.mjtTimer.mjTIMER_POSITION,
    "kinematics": mujoco.mjtTimer.mjTIMER_POS_KINEMATICS,
    "inertia": mujoco.mjtTimer.mjTIMER_POS_INERTIA,
    "collision": mujoco.mjtTimer.mjTIMER_POS_COLLISION,
    "collision_broad": mujoco.mjtTimer.mjTIMER_COL_BROAD,
    "collision_narrow": mujoco.mjtTimer.mjTIMER_COL_NARROW,
    "make_constraint": mujoco.mjtTimer.mjTIMER_POS_MAKE,
    "project_constraint": mujoco.mjtTimer.mjTIMER_POS_PROJECT,
    "velocity": mujoco.mjtTimer.mjTIMER_VELOCITY,
    "actuation": mujoco.mjtTimer.mjTIMER_ACTUATION,
    "constraint_solve": mujoco.mjtTimer.mjTIMER_CONSTRAINT,
    "advance": mujoco.mjtTimer.mjTIMER_ADVANCE,
}


def _record(ep: Episode) -> tuple[np.ndarray, np.ndarray, int, np.ndarray]:
    """Initial physics state, valve commands of every step, step count and final qpos of one episode."""
    ep.reset()
    model, data = ep.model, ep.data
    assert model is not None and data is not None, "Episode.reset builds the model and its data"
    spec = mujoco.mjtState.mjSTATE_INTEGRATION
    state = np.zeros(mujoco.mj_stateSize(model, spec))
    mujoco.mj_getState(model, data, state, spec)
    ctrls = []
    command = Command()
    while not ep.done:
        ep.step(command)
        ctrls.append(data.ctrl.copy())
    return state, np.array(ctrls), len(ctrls), data.qpos.copy()


#: Steps per slice: the episode and the bare replay alternate slice by slice within each repeat, so that a
#: change in machine load (other processes) hits both alike instead of one whole run.
SLICE_STEPS = 250


def _time_interleaved(
    ep: Episode, bare_data: mujoco.MjData, state: np.ndarray, ctrls: np.ndarray
) -> tuple[dict[str, float], int, str | None]:
    """One repeat: the episode and the bare replay, alternating every ``SLICE_STEPS`` steps.

    Returns wall-clock and CPU (thread) seconds of each side, the episode's step count and final event.
    """
    ep.reset()
    model = ep.model
    mujoco.mj_setState(model, bare_data, state, mujoco.mjtState.mjSTATE_INTEGRATION)
    mujoco.mj_forward(model, bare_data)
    command, ctrl, step = Command(), bare_data.ctrl, _MJ_STEP
    wall, cpu = time.perf_counter, time.thread_time
    times = dict.fromkeys(("episode_wall", "episode_cpu", "bare_wall", "bare_cpu"), 0.0)
    steps = 0
    for k, start_row in enumerate(range(0, len(ctrls), SLICE_STEPS)):
        rows = ctrls[start_row : start_row + SLICE_STEPS]
        # Alternate which side goes first so neither always runs with the other's data in the cache.
        for side in ("episode", "bare") if k % 2 == 0 else ("bare", "episode"):
            w0, c0 = wall(), cpu()
            if side == "episode":
                for _ in range(len(rows)):
                    if ep.done:
                        break
                    ep.step(command)
                    steps += 1
            else:
                for row in rows:
                    ctrl[:] = row
                    step(model, bare_data)
            times[f"{side}_wall"] += wall() - w0
            times[f"{side}_cpu"] += cpu() - c0
    while not ep.done:  # only if the replay were shorter than the episode (it is not: same commands)
        ep.step(command)
        steps += 1
    return times, steps, ep.last_event


def _replay(model: mujoco.MjModel, data: mujoco.MjData, state: np.ndarray, ctrls: np.ndarray) -> None:
    mujoco.mj_setState(model, data, state, mujoco.mjtState.mjSTATE_INTEGRATION)
    mujoco.mj_forward(model, data)
    for row in ctrls:
        data.ctrl[:] = row
        _MJ_STEP(model, data)


class _StageClock:
    """Seconds and calls accumulated per stage by :meth:`wrap`-ped callables."""

    def __init__(self) -> None:
        self.seconds = dict.fromkeys(STAGES, 0.0)
        self.calls = dict.fromkeys(STAGES, 0)

    def wrap(self, stage: str, fn: Callable[..., Any]) -> Callable[..., Any]:
        seconds, calls, clock = self.seconds, self.calls, time.perf_counter

        def timed(*args: Any) -> Any:
            t0 = clock()
            out = fn(*args)
            seconds[stage] += clock() - t0
            calls[stage] += 1
            return out

        return timed


def _timer_cost(n: int = 20000) -> tuple[float, float]:
    """(inside, whole) seconds a wrapped no-op adds per call: what its timer reads, and what the call costs."""

    def noop(*args: Any) -> None:
        return None

    clock = _StageClock()
    timed = clock.wrap("reference", noop)
    best_plain = best_timed = best_inside = float("inf")
    for _ in range(5):
        t0 = time.perf_counter()
        for _ in range(n):
            noop(1, 2)
        t1 = time.perf_counter()
        clock.seconds["reference"] = 0.0
        for _ in range(n):
            timed(1, 2)
        t2 = time.perf_counter()
        best_plain, best_timed = min(best_plain, t1 - t0), min(best_timed, t2 - t1)
        best_inside = min(best_inside, clock.seconds["reference"])
    return best_inside / n, (best_timed - best_plain) / n


@contextmanager
def _instrumented(ep: Episode, clock: _StageClock) -> Iterator[None]:
    """Wrap the stages of ``ep``'s step in ``clock``'s timers (instance and module attributes, restored after)."""
    patches = [
        (ep._reference, "step", "reference"),
        (ep.controller, "step", "controller"),
        (mujoco, "mj_step", "physics"),
        (sim.episode, "clamp_wrench", "ft_sensor"),
        (ep._sensor, "update", "ft_sensor"),
        (ep._sensor, "update_from_clamp", "ft_sensor"),
        (sim.episode, "sense_and_read", "ft_sensor"),
        (ep, "_observe", "observation"),
    ]
    # The same benchmark profiles older trees too: their sensor has ``update_from_clamp`` and no episode
    # ``sense_and_read`` (which also does the readout and the state checks, in the one compiled call).
    patches = [patch for patch in patches if hasattr(patch[0], patch[1])]
    saved = [(owner, name, owner.__dict__.get(name)) for owner, name, _ in patches]
    for owner, name, stage in patches:
        setattr(owner, name, clock.wrap(stage, getattr(owner, name)))
    try:
        yield
    finally:
        for owner, name, original in saved:
            if original is None:  # was a class attribute (a method): drop the instance's wrapper
                delattr(owner, name)
            else:
                setattr(owner, name, original)


def profile_stages(
    ep: Episode, bare_data: mujoco.MjData, state: np.ndarray, ctrls: np.ndarray, repeats: int
) -> dict[str, Any]:
    """Per-stage µs per episode step (medians over ``repeats`` instrumented, interleaved runs; module docstring)."""
    inside, whole = _timer_cost()
    per_repeat: dict[str, list[float]] = {name: [] for name in (*STAGES, "other", "bare_mj_step", "episode_total")}
    for _ in range(repeats):
        clock = _StageClock()
        with _instrumented(ep, clock):
            times, steps, _ = _time_interleaved(ep, bare_data, state, ctrls)
        attributed = 0.0
        for stage in STAGES:
            net = clock.seconds[stage] - clock.calls[stage] * inside
            per_repeat[stage].append(net / steps * 1e6)
            attributed += net + clock.calls[stage] * whole
        per_repeat["other"].append((times["episode_wall"] - attributed) / steps * 1e6)
        per_repeat["bare_mj_step"].append(times["bare_wall"] / len(ctrls) * 1e6)
        per_repeat["episode_total"].append(
            (times["episode_wall"] - sum(clock.calls.values()) * (whole - inside)) / steps * 1e6
        )
    result: dict[str, Any] = {name: round(statistics.median(values), 2) for name, values in per_repeat.items()}
    result["python_stages"] = round(
        sum(result[name] for name in ("reference", "controller", "ft_sensor", "observation", "other")), 2
    )
    result["timer_cost_us"] = {"inside": round(inside * 1e6, 3), "per_call": round(whole * 1e6, 3)}
    result["unit"] = "us per step"
    return result


class _MjStageClock:
    """Per-step deltas of MuJoCo's stage timers and solver counts, collected around every ``mj_step``."""

    def __init__(self) -> None:
        self.totals = dict.fromkeys((*MJ_TIMERS, "solver_niter", "ncon", "nefc"), 0.0)
        self.steps = 0

    def wrap(self, step: Callable[[mujoco.MjModel, mujoco.MjData], None]) -> Callable[..., None]:
        timers = [(name, int(index)) for name, index in MJ_TIMERS.items()]
        totals = self.totals

        def timed(model: mujoco.MjModel, data: mujoco.MjData) -> None:
            # MuJoCo accumulates each timer over the steps; resets zero them, so take the difference per step.
            before = [data.timer[index].duration for _, index in timers]
            step(model, data)
            for (name, index), start in zip(timers, before, strict=True):
                totals[name] += float(data.timer[index].duration - start)
            totals["solver_niter"] += int(data.solver_niter[: max(1, data.nisland)].sum())
            totals["ncon"] += data.ncon
            totals["nefc"] += data.nefc
            self.steps += 1

        return timed

    def summary(self) -> dict[str, Any]:
        n = max(1, self.steps)
        out: dict[str, Any] = {"steps": self.steps}
        out.update({name: round(self.totals[name] / n * 1e6, 2) for name in MJ_TIMERS})
        out.update({name: round(self.totals[name] / n, 2) for name in ("solver_niter", "ncon", "nefc")})
        return out


@contextmanager
def _mj_stage_clock() -> Iterator[_MjStageClock]:
    clock = _MjStageClock()
    mujoco.mj_step = clock.wrap(_MJ_STEP)
    try:
        yield clock
    finally:
        mujoco.mj_step = _MJ_STEP


def mj_stage_profile(line_names: list[str] | None = None) -> dict[str, Any]:
    """``mj_step`` stage timers (µs per step) and solver counts per workload and line (module docstring)."""
    from server.workflows.probe import record_case
    from sim.catalog import builtin_lines
    from sim.conditions import PAPER_CONDITIONS

    if line_names is None:
        by_stiffness = sorted(builtin_lines().values(), key=lambda line: line.bending_stiffness_Nm2)
        line_names = ["A", by_stiffness[-1].name, by_stiffness[0].name]
    out: dict[str, Any] = {"unit": "us per step (mean over the workload's steps)"}
    for name in line_names:
        line = get_line(name)
        rows: dict[str, Any] = {"bending_stiffness_Nm2": line.bending_stiffness_Nm2}
        with _mj_stage_clock() as clock:
            record_case(line, 1, seed=0)
        rows["probe_take"] = clock.summary()
        episode = Episode(line, PAPER_CONDITIONS[3], seed=0)
        command = episode.initial_command
        with _mj_stage_clock() as clock:
            while not episode.done and clock.steps < 10_000:
                episode.step(command)
        rows["insertion"] = {**clock.summary(), "event": episode.last_event}
        out[line.name] = rows
    return out


def run(repeats: int = 5, line_name: str = "A", profile: bool = False) -> dict[str, Any]:
    """Run the benchmark; returns the JSON-able result (see module docstring)."""
    line = get_line(line_name)
    t0 = time.perf_counter()
    ep = Episode(line, InitialCondition(), seed=0)
    build_s = time.perf_counter() - t0
    state, ctrls, n_steps, final_qpos = _record(ep)
    if n_steps == 0:
        # The cell settles before t = 0 (``CellConfig.settle_s``); a line that already ends the episode there
        # (a heavy, soft line sags off the sleeve entrance: "escaped") leaves no step to time.
        raise InvalidParameterError(
            "line",
            f"{line.name}: the episode ended ({ep.last_event}) during the {ep.config.settle_s:g} s settling hold, "
            "before its first step, so there is nothing to time",
            allowed="a line type whose episode runs at least one step (e.g. A, B or a catalog kind)",
        )
    bare_data = mujoco.MjData(ep.model)
    _replay(ep.model, bare_data, state, ctrls)
    replay_error_m = float(np.abs(bare_data.qpos - final_qpos).max())
    runs, resets_s, events = [], [], []
    for _ in range(repeats):
        r0 = time.perf_counter()
        ep.reset()
        resets_s.append(time.perf_counter() - r0)
        times, steps, event = _time_interleaved(ep, bare_data, state, ctrls)
        runs.append(times)
        events.append(event)
    episode_s = [r["episode_wall"] for r in runs]
    bare_s = [r["bare_wall"] for r in runs]
    episode_cpu = [r["episode_cpu"] for r in runs]
    bare_cpu = [r["bare_cpu"] for r in runs]
    sim_time_s = n_steps * ep.timestep_s
    ep_med, bare_med = statistics.median(episode_s), statistics.median(bare_s)
    ep_cpu_med, bare_cpu_med = statistics.median(episode_cpu), statistics.median(bare_cpu)
    assert ep.cell is not None and ep.model is not None, "Episode.reset builds the cell and its model"
    result: dict[str, Any] = {
        "benchmark": "sim.episode",
        "line": line.name,
        "condition": InitialCondition().to_dict(),
        "repeats": repeats,
        "slice_steps": SLICE_STEPS,
        "n_steps": n_steps,
        "sim_time_s": round(sim_time_s, 3),
        "events": events,
        "line_vertices": ep.cell.disc.n_vertices,
        "nv": ep.model.nv,
        "build_s": round(build_s, 4),
        "reset_median_s": round(statistics.median(resets_s), 4),
        "episode_median_s": round(ep_med, 4),
        "episode_steps_per_s": round(n_steps / ep_med, 1),
        "real_time_factor": round(sim_time_s / ep_med, 2),
        "bare_median_s": round(bare_med, 4),
        "bare_steps_per_s": round(n_steps / bare_med, 1),
        "bare_real_time_factor": round(sim_time_s / bare_med, 2),
        "overhead": round(ep_med / bare_med - 1.0, 4),
        "python_us_per_step": round((ep_med - bare_med) / n_steps * 1e6, 2),
        "paired_overhead_median": round(
            statistics.median(e / b for e, b in zip(episode_s, bare_s, strict=True)) - 1.0, 4
        ),
        "best_real_time_factor": round(sim_time_s / min(episode_s), 2),
        "best_overhead": round(min(e / b for e, b in zip(episode_s, bare_s, strict=True)) - 1.0, 4),
        # CPU time of this thread: what the work costs without the time other processes held the core.
        "cpu_real_time_factor": round(sim_time_s / ep_cpu_med, 2),
        "cpu_bare_real_time_factor": round(sim_time_s / bare_cpu_med, 2),
        "cpu_overhead": round(ep_cpu_med / bare_cpu_med - 1.0, 4),
        "cpu_python_us_per_step": round((ep_cpu_med - bare_cpu_med) / n_steps * 1e6, 2),
        "replay_max_qpos_error": replay_error_m,
        "episode_s_all": [round(v, 4) for v in episode_s],
        "bare_s_all": [round(v, 4) for v in bare_s],
        "targets": TARGETS,
    }
    result["meets_targets"] = {
        "real_time_factor": result["real_time_factor"] >= TARGETS["real_time_factor_min"],
        "overhead": result["overhead"] <= TARGETS["overhead_max"],
    }
    if profile:
        result["profile"] = profile_stages(ep, bare_data, state, ctrls, repeats)
    return result


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.bench_sim", description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=5, help="timed repeats (median reported), default 5")
    parser.add_argument("--line", default="A", help="built-in line type name or JSON file, default A")
    parser.add_argument("--json", action="store_true", help="compact one-line JSON (default: indented)")
    parser.add_argument("--profile", action="store_true", help="add per-stage µs per step (instrumented repeats)")
    parser.add_argument(
        "--mj-stages",
        action="store_true",
        help="add MuJoCo's own per-stage µs per mj_step for a probe take and an insertion of A, a stiff and a soft line",
    )
    args = parser.parse_args(argv)
    if args.repeats < 1:
        parser.error("--repeats must be >= 1")
    try:
        result = run(args.repeats, args.line, profile=args.profile)
        if args.mj_stages:
            result["mj_stages"] = mj_stage_profile()
    except SimError as exc:  # a bad line type is the user's mistake: one line, exit 2, like argparse
        print(f"{parser.prog}: error: {exc}", file=sys.stderr)
        return 2
    print(json.dumps(result) if args.json else json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
