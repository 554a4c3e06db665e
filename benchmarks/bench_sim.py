"""Speed of the simulated cell: a full Type A insertion episode against bare ``mj_step`` on the same model.

    .venv/bin/python -m benchmarks.bench_sim [--repeats N] [--line A] [--json]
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
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time

import mujoco
import numpy as np

from sim.catalog import get_line
from sim.conditions import InitialCondition
from sim.episode import Command, Episode

TARGETS = {"real_time_factor_min": 5.0, "overhead_max": 0.25}


def _record(ep: Episode) -> tuple[np.ndarray, np.ndarray, int, np.ndarray]:
    """Initial physics state, valve commands of every step, step count and final qpos of one episode."""
    ep.reset()
    spec = mujoco.mjtState.mjSTATE_INTEGRATION
    state = np.zeros(mujoco.mj_stateSize(ep.model, spec))
    mujoco.mj_getState(ep.model, ep.data, state, spec)
    ctrls = []
    command = Command()
    while not ep.done:
        ep.step(command)
        ctrls.append(ep.data.ctrl.copy())
    return state, np.array(ctrls), len(ctrls), ep.data.qpos.copy()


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
    command, ctrl, step = Command(), bare_data.ctrl, mujoco.mj_step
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
        mujoco.mj_step(model, data)


def run(repeats: int = 5, line_name: str = "A") -> dict:
    """Run the benchmark; returns the JSON-able result (see module docstring)."""
    line = get_line(line_name)
    t0 = time.perf_counter()
    ep = Episode(line, InitialCondition(), seed=0)
    build_s = time.perf_counter() - t0
    state, ctrls, n_steps, final_qpos = _record(ep)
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
    result = {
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
        "paired_overhead_median": round(statistics.median(e / b for e, b in zip(episode_s, bare_s)) - 1.0, 4),
        "best_real_time_factor": round(sim_time_s / min(episode_s), 2),
        "best_overhead": round(min(e / b for e, b in zip(episode_s, bare_s)) - 1.0, 4),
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
    return result


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.bench_sim", description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=5, help="timed repeats (median reported), default 5")
    parser.add_argument("--line", default="A", help="built-in line type name or JSON file, default A")
    parser.add_argument("--json", action="store_true", help="compact one-line JSON (default: indented)")
    args = parser.parse_args(argv)
    if args.repeats < 1:
        parser.error("--repeats must be >= 1")
    result = run(args.repeats, args.line)
    print(json.dumps(result) if args.json else json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
