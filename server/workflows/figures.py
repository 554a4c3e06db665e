"""PNG figures of the paper's analogues (matplotlib, Agg backend).

* :func:`plot_probe_case` — Fig. 8: the feature samples of one probe case over time.
* :func:`plot_probe_summary` — Fig. 8 for all 18 cases: per case, each feature's mean, ± one standard
  deviation and its 10–90 % range, so one sees which cases the features tell apart.
* :func:`plot_insertions` — Fig. 11/12/15: per condition, tip depth vs sleeve end (held pushes shaded),
  forces, moments (with the moment about the sleeve entrance), the LVQ class, and the offsets x_d (x, z)
  and sleeve roll over time.
* :func:`plot_membership` — Fig. 14, through ``learning.fuzzy.plot_membership_functions``.
* :func:`plot_confusion` — confusion matrices through ``learning.metrics.plot_confusion``.
* :func:`plot_sweep` — beyond the paper: success rate over a grid of initial conditions.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import numpy.typing as npt

from learning.dataset import Dataset
from learning.features import FEATURE_NAMES
from server.workflows.success import SuccessSummary

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    from server.workflows.condition_sweep import SweepReport
    from server.workflows.probe import CaseRecording


def _save(fig: Figure, path: str | os.PathLike[str]) -> Path:
    path = Path(path)
    tmp = path.with_name(f".{path.stem}.tmp.png")
    fig.savefig(tmp, dpi=110)
    plt.close(fig)
    os.replace(tmp, path)
    return path


def plot_probe_case(recording: CaseRecording, path: str | os.PathLike[str]) -> Path:
    """Fig. 8 analogue: Fx, Fy, Fz [N] and Mx, Mz [N·m] samples of one case; flagged samples marked."""
    fig, (ax_f, ax_m) = plt.subplots(2, 1, figsize=(9, 5.5), sharex=True)
    t = recording.time_s
    for j, name in enumerate(FEATURE_NAMES):
        ax = ax_f if j < 3 else ax_m
        ax.plot(t, recording.X[:, j], lw=1.0, label=name)
    for ax in (ax_f, ax_m):
        flagged = np.flatnonzero(recording.flagged)
        if flagged.size:
            ax.scatter(t[flagged], np.zeros(flagged.size), s=6, c="red", label="audit flagged", zorder=3)
        for boundary in t[np.flatnonzero(np.diff(recording.take)) + 1]:
            ax.axvline(boundary, color="0.8", lw=0.8)
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right", fontsize=8, ncol=4)
    ax_f.set_ylabel("force [N]")
    ax_m.set_ylabel("moment [N·m]")
    ax_m.set_xlabel("time [s]  (grey lines: re-seat at the entrance)")
    from sim.contact_state import instruction

    fig.suptitle(f"Probe case {recording.case} ({instruction(recording.case)}), line {recording.line}")
    fig.tight_layout()
    return _save(fig, path)


def probe_case_statistics(dataset: Dataset) -> dict[str, np.ndarray]:
    """Per class 1..18 (rows) and feature (columns, :data:`FEATURE_NAMES`): ``mean``, ``std``, ``p10``, ``p90``
    and ``n`` (samples per class) of the dataset's unflagged samples; NaN rows for a class without samples."""
    from sim.contact_state import CLASSES

    keep = ~dataset.flagged
    stats = {name: np.full((len(CLASSES), len(FEATURE_NAMES)), np.nan) for name in ("mean", "std", "p10", "p90")}
    counts = np.zeros(len(CLASSES), dtype=np.int64)
    for row, label in enumerate(CLASSES):
        x = dataset.X[keep & (dataset.y == label)]
        counts[row] = len(x)
        if len(x):
            stats["mean"][row], stats["std"][row] = x.mean(axis=0), x.std(axis=0)
            stats["p10"][row], stats["p90"][row] = np.percentile(x, [10, 90], axis=0)
    return {**stats, "n": counts}


def plot_probe_summary(dataset: Dataset, path: str | os.PathLike[str], *, title: str | None = None) -> Path:
    """Fig. 8 for every case: one panel per feature (Fx, Fy, Fz [N], Mx, Mz [N·m]); per case its mean (dot),
    ± one standard deviation (thick bar) and 10–90 % range (thin bar) over the unflagged samples."""
    from sim.contact_state import CLASSES, motion_of

    stats = probe_case_statistics(dataset)
    cases = np.asarray(CLASSES)
    fig, axes = plt.subplots(len(FEATURE_NAMES), 1, figsize=(10, 9.5), sharex=True)
    for j, (ax, name) in enumerate(zip(axes, FEATURE_NAMES, strict=True)):
        mean, std = stats["mean"][:, j], stats["std"][:, j]
        ax.vlines(cases, stats["p10"][:, j], stats["p90"][:, j], color="0.6", lw=1.0, label="10–90 %")
        ax.vlines(cases, mean - std, mean + std, color="tab:blue", lw=4.0, alpha=0.6, label="± 1 s.d.")
        ax.plot(cases, mean, "o", color="tab:blue", ms=4, label="mean")
        ax.axhline(0.0, color="0.3", lw=0.6)
        ax.set_ylabel(f"{name} [{'N' if name.startswith('F') else 'N·m'}]")
        ax.grid(alpha=0.3)
    axes[0].legend(loc="upper right", fontsize=8, ncol=3)
    signs = {-1: "−", 0: "0", 1: "+"}
    axes[-1].set_xticks(cases)
    axes[-1].set_xticklabels(
        [f"{c}\n{signs[dx]}{signs[dz]}{signs[dphi]}" for c, (dx, dz, dphi) in ((c, motion_of(c)) for c in cases)],
        fontsize=7,
    )
    axes[-1].set_xlabel("probe case (below: push x, push z, roll sign)")
    lines = ", ".join(sorted({str(v) for v in dataset.line}))
    fig.suptitle(title or f"Probe features per case, line {lines} ({int(stats['n'].sum())} unflagged samples)")
    fig.tight_layout()
    return _save(fig, path)


def plot_insertions(
    runs: Sequence[dict[str, Any]], names: Sequence[str], path: str | os.PathLike[str], *, title: str
) -> Path:
    """Fig. 11/12/15 analogue: one column per condition (run dicts with a ``trace``)."""
    fig, axes = plt.subplots(5, len(runs), figsize=(4.2 * len(runs), 11), sharex="col", squeeze=False)
    for col, (run, name) in enumerate(zip(runs, names, strict=True)):
        tr = run.get("trace")
        if not tr:
            continue
        t = np.asarray(tr["time_s"])
        ax = axes[0, col]
        ax.plot(t, 1000 * np.asarray(tr["insertion_depth_m"]), label="tip depth")
        ax.axhline(1000 * run["sleeve_length_m"], ls="--", color="k", label="sleeve end")
        ax.set_title(f"condition {name}: {run['event']}")
        ax.set_ylabel("depth [mm]")
        if "holding" in tr:
            ax.fill_between(
                t,
                0,
                1,
                where=np.asarray(tr["holding"]) > 0,
                transform=ax.get_xaxis_transform(),
                color="tab:orange",
                alpha=0.25,
                lw=0,
                label="push held",
            )
        ax.legend(fontsize=7)
        w = np.asarray(tr["wrench"])
        for j, lab in ((0, "Fx"), (1, "Fy"), (2, "Fz")):
            axes[1, col].plot(t, w[:, j], lw=0.8, label=lab)
        axes[1, col].set_ylabel("force [N]")
        for j, lab in ((3, "Mx"), (5, "Mz")):
            axes[2, col].plot(t, w[:, j], lw=0.8, label=lab)
        moments = [w[:, 3], w[:, 5]]
        if "entrance_moment_Nm" in tr:
            moments.append(np.asarray(tr["entrance_moment_Nm"]))
            axes[2, col].plot(t, moments[-1], lw=0.8, color="k", label="M_e (about the entrance)")
        _robust_ylim(axes[2, col], np.concatenate(moments))
        axes[2, col].set_ylabel("moment [N·m]")
        classes = np.asarray(tr["label"])
        axes[3, col].step(t, np.where(classes > 0, classes, np.nan), where="post")
        axes[3, col].set_ylim(0, 19)
        axes[3, col].set_ylabel("LVQ class")
        off = 1000 * np.asarray(tr["line_offset_m"])
        axes[4, col].plot(t, off[:, 0], label="x_d x [mm]")
        axes[4, col].plot(t, off[:, 2], label="x_d z [mm]")
        axes[4, col].plot(t, np.degrees(np.asarray(tr["sleeve_roll_rad"])), label="roll [deg]")
        axes[4, col].set_xlabel("time [s]")
        for row in (1, 2, 4):
            axes[row, col].legend(fontsize=7)
        for row in range(5):
            axes[row, col].grid(alpha=0.3)
    fig.suptitle(title)
    fig.tight_layout()
    return _save(fig, path)


def _robust_ylim(ax: Axes, values: np.ndarray) -> None:
    """Zoom on the bulk of ``values`` when a few-millisecond impact spike would flatten everything else
    (the spike then runs off the axis, which the title says)."""
    values = values[np.isfinite(values)]
    if values.size == 0:
        return
    lo, hi = np.percentile(values, [0.2, 99.8])
    span = max(hi - lo, 1e-9)
    if values.min() < lo - 2 * span or values.max() > hi + 2 * span:
        ax.set_ylim(lo - 0.3 * span, hi + 0.3 * span)
        ax.set_title("(impact spikes clipped)", fontsize=7, loc="right")


def plot_membership(dataset: Dataset, path: str | os.PathLike[str], *, label: int = 7) -> Path:
    """Fig. 14 analogue: the membership functions of rule ``label`` designed from ``dataset``."""
    from learning.fuzzy import FuzzyRuleBase, plot_membership_functions

    keep = ~dataset.flagged
    rules = FuzzyRuleBase.from_measurements(dataset.X[keep], dataset.y[keep])
    return Path(plot_membership_functions(rules, path, label=label))


def plot_confusion(matrix: npt.ArrayLike, path: str | os.PathLike[str], *, title: str) -> Path:
    """Confusion matrix (rows = true class) through the learning package's plot helper."""
    from learning.metrics import plot_confusion as _plot

    return Path(_plot(np.asarray(matrix), path, title=title))


def plot_sweep(report: SweepReport, path: str | os.PathLike[str]) -> Path | None:
    """Success of a :class:`~server.workflows.condition_sweep.SweepReport` against its varied axis: one axis
    gives a line per row (model, straight push), two give a heatmap of the model's row.

    Returns None (nothing drawn) when no axis or all three vary — a table reads better then.
    """
    from server.workflows.condition_sweep import AXES

    labels = dict(AXES)
    if len(report.varied) == 1:
        axis = report.varied[0]
        fig, ax = plt.subplots(figsize=(6.4, 3.6))
        for row, style in (("lvq", "o-"), ("none", "s--")):
            cells = [c for c in report.cells if c.row == row]
            if cells:
                ax.plot(
                    [c.condition[axis] for c in cells],
                    [100 * c.success_rate for c in cells],
                    style,
                    label="corrected by the model" if row == "lvq" else "straight push (no correction)",
                )
        ax.set_xlabel(labels[axis])
        ax.set_ylabel(f"success over {report.seeds} seeds, %")
        ax.set_ylim(-5, 105)
        ax.grid(alpha=0.3)
        ax.legend(loc="best", fontsize=8)
    elif len(report.varied) == 2:
        a, b = report.varied
        cells = [c for c in report.cells if c.row == "lvq"]
        xs = sorted({c.condition[a] for c in cells})
        ys = sorted({c.condition[b] for c in cells})
        grid = np.full((len(ys), len(xs)), np.nan)
        for c in cells:
            grid[ys.index(c.condition[b]), xs.index(c.condition[a])] = 100 * c.success_rate
        fig, ax = plt.subplots(figsize=(6.4, 4.4))
        image = ax.imshow(grid, origin="lower", vmin=0, vmax=100, cmap="viridis", aspect="auto")
        ax.set_xticks(range(len(xs)), [f"{v:g}" for v in xs])
        ax.set_yticks(range(len(ys)), [f"{v:g}" for v in ys])
        for (i, j), value in np.ndenumerate(grid):
            ax.text(j, i, f"{value:.0f}", ha="center", va="center", color="w" if value < 60 else "k", fontsize=8)
        ax.set_xlabel(labels[a])
        ax.set_ylabel(labels[b])
        fig.colorbar(image, ax=ax, label=f"success over {report.seeds} seeds, %")
    else:
        return None
    ax.set_title(f"line {report.line}: insertion success by initial condition")
    fig.tight_layout()
    return _save(fig, path)


class _StudyCellView(Protocol):
    @property
    def summary(self) -> SuccessSummary: ...


class _StudyView(Protocol):
    """What :func:`plot_study` reads of a study report (typed here: the study module imports this one)."""

    @property
    def source(self) -> str: ...
    @property
    def targets(self) -> list[dict[str, Any]]: ...
    @property
    def conditions(self) -> list[str]: ...
    @property
    def models(self) -> list[str]: ...
    @property
    def seeds(self) -> int: ...
    def cell(self, target: str, model: str, condition: str) -> _StudyCellView: ...


def plot_study(report: _StudyView, path: str | os.PathLike[str]) -> Path:
    """Heat map of a :class:`~server.workflows.study.StudyReport`: success (%) per target (rows, sorted by
    bending-stiffness ratio to the source) and per model × condition (columns)."""
    columns = [(m, c) for m in report.models for c in report.conditions]
    grid = np.array(
        [[100 * report.cell(t["name"], m, c).summary.success_rate for m, c in columns] for t in report.targets],
        dtype=float,
    )
    fig, ax = plt.subplots(figsize=(max(6.0, 2.4 + 0.42 * len(columns)), max(3.0, 1.6 + 0.32 * len(report.targets))))
    image = ax.imshow(grid, cmap="RdYlGn", vmin=0, vmax=100, aspect="auto")
    ax.set_xticks(range(len(columns)), [f"{m}\nc{c}" for m, c in columns], fontsize=7)
    ax.set_yticks(
        range(len(report.targets)), [f"{t['name']} ({t['stiffness_ratio']:.2f})" for t in report.targets], fontsize=7
    )
    for i in range(grid.shape[0]):
        for j in range(grid.shape[1]):
            ax.text(j, i, f"{grid[i, j]:.0f}", ha="center", va="center", fontsize=6)
    for k in range(1, len(report.models)):
        ax.axvline(k * len(report.conditions) - 0.5, color="black", lw=1)
    ax.set_ylabel("target (EI ratio to source)", fontsize=8)
    ax.set_title(f"Insertion success (%), source {report.source}, {report.seeds} seeds a cell", fontsize=9)
    fig.colorbar(image, ax=ax, fraction=0.03, pad=0.02)
    fig.tight_layout()
    return _save(fig, path)
