"""Speed of the simulated cell: a full Type A insertion episode against bare ``mj_step`` on the same model.

    .venv/bin/python -m benchmarks.bench_sim [--repeats N] [--line A] [--json]
    liveline bench sim [--repeats N] [--line A] [--json]

The episode is the aligned straight push (condition x = z = 0, roll 0) from the entrance to the sleeve end:
for Type A 79 mm at 0.01 m/s, about 8 200 control steps of 1 ms, headless (no pacing). Each repeat times

* ``episode``: ``Episode.step`` until the ``inserted`` event — physics plus both impedance controllers,
  reference, D/A and encoder quantisation, the F/T sensor chain, the observation and the event checks;
* ``bare``: the same number of ``mj_step`` calls on the same model from the same initial state, replaying
  the valve commands recorded from the episode (so the physics does exactly the same work).

The two are interleaved so that machine load affects both alike. Reported: medians over the repeats,
steps/s, real-time factor (simulated s per wall s) and the overhead of the episode over bare stepping;
on a shared machine also the best repeat (``best_*``; the overhead from the best interleaved pair).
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


def _time_episode(ep: Episode) -> tuple[float, int, str | None]:
    ep.reset()
    command = Command()
    steps = 0
    start = time.perf_counter()
    while not ep.done:
        ep.step(command)
        steps += 1
    return time.perf_counter() - start, steps, ep.last_event


def _time_bare(model: mujoco.MjModel, data: mujoco.MjData, state: np.ndarray, ctrls: np.ndarray) -> float:
    mujoco.mj_setState(model, data, state, mujoco.mjtState.mjSTATE_INTEGRATION)
    mujoco.mj_forward(model, data)
    ctrl = data.ctrl
    step = mujoco.mj_step
    start = time.perf_counter()
    for row in ctrls:
        ctrl[:] = row
        step(model, data)
    return time.perf_counter() - start


def run(repeats: int = 5, line_name: str = "A") -> dict:
    """Run the benchmark; returns the JSON-able result (see module docstring)."""
    line = get_line(line_name)
    t0 = time.perf_counter()
    ep = Episode(line, InitialCondition(), seed=0)
    build_s = time.perf_counter() - t0
    state, ctrls, n_steps, final_qpos = _record(ep)
    bare_data = mujoco.MjData(ep.model)
    _time_bare(ep.model, bare_data, state, ctrls)
    replay_error_m = float(np.abs(bare_data.qpos - final_qpos).max())
    episode_s, bare_s, resets_s, events = [], [], [], []
    for _ in range(repeats):
        r0 = time.perf_counter()
        ep.reset()
        resets_s.append(time.perf_counter() - r0)
        wall, steps, event = _time_episode(ep)
        episode_s.append(wall)
        events.append(event)
        bare_s.append(_time_bare(ep.model, bare_data, state, ctrls))
    sim_time_s = n_steps * ep.timestep_s
    ep_med, bare_med = statistics.median(episode_s), statistics.median(bare_s)
    result = {
        "benchmark": "sim.episode",
        "line": line.name,
        "condition": InitialCondition().to_dict(),
        "repeats": repeats,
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
        "best_real_time_factor": round(sim_time_s / min(episode_s), 2),
        "best_overhead": round(min(e / b for e, b in zip(episode_s, bare_s)) - 1.0, 4),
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
