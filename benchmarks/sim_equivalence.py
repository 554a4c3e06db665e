"""Bit-for-bit check of the simulated cell between two trees: dump every per-step array, then compare dumps.

    # in each tree (e.g. main and a branch), with that tree first on PYTHONPATH:
    python -m benchmarks.sim_equivalence dump OUT.npz [--model MODEL]
    python -m benchmarks.sim_equivalence compare A.npz B.npz

``dump`` runs, for lines A and B in the paper's conditions 1-3, an :class:`Episode` under a fixed, seeded
command sequence (offsets, rolls, holds; 4 s at most) twice — a fresh build and a reset that restores the
settled state with another seed — recording every observation field, and the final qpos, ctrl and line
vertices; the straight Type A push to ``inserted``; and, with ``--model`` (a saved LVQ model), the
discrete-event insertion (``run_insertion``, 6 s at most) of the same six cases, its trace and decisions.
``compare`` exits 1 and names the arrays that differ (NaN equal to NaN). Speed-ups of the per-step code must
leave every array identical.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from sim.catalog import get_line
from sim.conditions import PAPER_CONDITIONS, InitialCondition
from sim.episode import Command, Episode, Observation

MAX_STEPS = 4000
FIELDS = ("time_s", "wrench", "tip_pos_m", "insertion_depth_m", "sleeve_roll_rad", "line_offset_m", "in_contact")


def _commands(n: int = 60, seed: int = 123) -> list[Command]:
    rng = np.random.default_rng(seed)
    commands = []
    for _ in range(n):
        x, y, z = (float(v) for v in rng.uniform(-0.01, 0.01, 3))
        roll, advance = float(rng.uniform(-0.2, 0.2)), bool(rng.random() < 0.8)
        commands.append(Command(line_offset_m=(x, y, z), sleeve_roll_rad=roll, advance=advance))
    return commands


def _record(out: dict[str, np.ndarray], key: str, observations: list[Observation], ep: Episode) -> None:
    assert ep.data is not None  # built by the constructor
    for name in FIELDS:
        out[f"{key}_{name}"] = np.array([getattr(o, name) for o in observations])
    out[f"{key}_entrance_distance_m"] = np.array([o.entrance_distance_m for o in observations])
    out[f"{key}_event"] = np.array([str(o.event) for o in observations])
    out[f"{key}_final_qpos"] = ep.data.qpos.copy()
    out[f"{key}_final_ctrl"] = ep.data.ctrl.copy()
    out[f"{key}_final_vertices"] = ep.line_vertices_m()


def dump(path: str, model_path: str | None) -> None:
    out: dict[str, np.ndarray] = {}
    commands = _commands()
    for line_name in ("A", "B"):
        for number, condition in PAPER_CONDITIONS.items():
            ep = Episode(get_line(line_name), condition, seed=7)
            for seed in (7, 8):  # the second reset restores the settled state and replays only the sensor
                observations = [ep.reset(seed=seed)]
                while not ep.done and len(observations) <= MAX_STEPS:
                    step = len(observations) - 1
                    command = commands[(step // 67) % len(commands)] if step >= 300 else ep.initial_command
                    observations.append(ep.step(command))
                _record(out, f"{line_name}{number}_seed{seed}", observations, ep)
    ep = Episode(get_line("A"), InitialCondition(), seed=0)
    observations = [ep.reset()]
    while not ep.done:
        observations.append(ep.step(Command()))
    _record(out, "straight_A", observations, ep)
    if model_path is None:
        print("no --model: the discrete-event insertions are not dumped", file=sys.stderr)
    else:
        from learning.model_file import load_model
        from server.workflows.insertion import run_insertion

        model, _ = load_model(model_path)
        for line_name in ("A", "B"):
            for number, condition in PAPER_CONDITIONS.items():
                result = run_insertion(model, get_line(line_name), condition, seed=number, max_time_s=6.0)
                key = f"insertion_{line_name}{number}"
                for name, values in result.trace.items():
                    out[f"{key}_{name}"] = values
                out[f"{key}_decisions"] = np.array(
                    [
                        [d["time_s"], d["label"] or 0, *d["line_offset_m"], d["sleeve_roll_rad"]]
                        for d in result.decisions
                    ]
                )
                out[f"{key}_event"] = np.array(result.event)
    np.savez(path, **out)  # type: ignore[arg-type]  # numpy's stub types **kwds as allow_pickle
    print(f"{len(out)} arrays -> {path}", file=sys.stderr)


def compare(path_a: str, path_b: str) -> int:
    a, b = np.load(path_a), np.load(path_b)
    names = sorted(set(a.files) | set(b.files))
    differing = [
        name
        for name in names
        if name not in a.files
        or name not in b.files
        or not np.array_equal(a[name], b[name], equal_nan=a[name].dtype.kind == "f")
    ]
    print(f"{len(names)} arrays, {len(differing)} differ" + (f": {', '.join(differing)}" if differing else ""))
    return 1 if differing else 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.sim_equivalence", description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    p_dump = sub.add_parser("dump", help="run the episodes and write their arrays to an .npz")
    p_dump.add_argument("out")
    p_dump.add_argument("--model", help="saved LVQ model (base path) for the discrete-event insertions")
    p_compare = sub.add_parser("compare", help="compare two dumps; exit 1 if any array differs")
    p_compare.add_argument("a")
    p_compare.add_argument("b")
    args = parser.parse_args(argv)
    if args.command == "dump":
        dump(args.out, args.model)
        return 0
    return compare(args.a, args.b)


if __name__ == "__main__":
    sys.exit(main())
