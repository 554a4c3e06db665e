"""What every export holds: one table of frames at one rate, its features, its episodes and its provenance.

Two rates are built from the same dataset:

* ``frames`` — the 15 Hz feature samples (one row per window mean), built from the dataset alone;
* ``raw`` — the 1 kHz record of every take (all six wrench axes, commanded line offset and sleeve roll,
  measured tip position, insertion depth), built from the takes' traces.

One episode is one continuous take: the line is re-seated at the sleeve entrance between takes, so a case's
takes are never glued together. Virtual samples (fuzzy or rescaled data) were never a take: each class of a
virtual recording is one episode (its ``take`` is the class label), so an episode still holds one task. A take is found from the trace's ``take`` column when the trace has one;
otherwise from the 15 Hz window grid: within a take window ``j`` ends ``floor((j + 1)·r)`` steps after the
take's start (``r`` = stream rate / sample rate), and a sample off that grid starts a new take (looking
back a few samples for where it began). A take that ended 0 or 1 step past a window boundary puts the next
take's first window on the old grid, so its boundary can be off by a sample or two (or, with a whole-number
``r``, missed); traces with a ``take`` column have no such case.
Samples timed on the sample clock instead (every time a whole multiple of ``1 / sample rate``: uploads,
synthetic data) have no takes to find; they are cut where that multiple does not step by one. A take from
which samples were dropped (a dataset built without flagged samples) is split at the gap, because an episode's
frames must be contiguous; the episode keeps its take number and its first window index.

Frame: the paper frame (y insertion axis, the line moves in −y, x lateral, z up, sleeve roll φ about x); the
wrench is the wrist sensor's, about the clamp. Units: N, N·m, mm, degrees, s — named in every feature.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from learning.classes import CLASSES, motion_of
from learning.dataset import Dataset
from learning.features import FEATURE_NAMES
from server.errors import Invalid
from server.exports.provenance import provenance
from sim.protocol import ProbeProtocol

RATES = ("frames", "raw")
#: The task of a frame is its contact class; ``TASKS[k - 1]`` describes class k (the class codec's words).
TASKS: tuple[str, ...] = tuple(motion_of(k).describe() for k in CLASSES)
ACTION_NAMES_FRAMES = ("line_offset_x_mm", "line_offset_z_mm", "sleeve_roll_deg")
ACTION_NAMES_RAW = ("line_offset_x_mm", "line_offset_y_mm", "line_offset_z_mm", "sleeve_roll_deg")
WRENCH_NAMES = ("Fx_N", "Fy_N", "Fz_N", "Mx_Nm", "My_Nm", "Mz_Nm")
TIP_NAMES = ("tip_x_mm", "tip_y_mm", "tip_z_mm")
ProgressFn = Callable[[int, int], None]


@dataclass(frozen=True)
class Feature:
    """One exported column: LeRobot ``dtype`` (``float32`` | ``int64``), per-frame ``shape`` and axis ``names``."""

    dtype: str
    shape: tuple[int, ...]
    names: tuple[str, ...] | None
    description: str


@dataclass(frozen=True)
class EpisodeInfo:
    """Rows ``[start, stop)`` of the table: one continuous take of one recording."""

    index: int
    start: int
    stop: int
    recording: str
    line: str
    case: int
    take: int
    first_window: int
    source: str
    action_source: str

    @property
    def length(self) -> int:
        return self.stop - self.start


@dataclass(frozen=True)
class ExportTable:
    """Frames of one rate. ``columns[name]`` has shape ``(n,) + features[name].shape`` (scalars ``(n,)``)."""

    rate: str
    fps: float
    columns: dict[str, np.ndarray]
    features: dict[str, Feature]
    episodes: tuple[EpisodeInfo, ...]
    provenance: dict[str, Any]
    #: ``frames``: the dataset row of each frame (so episodes map back to samples); ``raw``: None.
    dataset_rows: np.ndarray | None = None

    def __len__(self) -> int:
        return int(len(self.columns["index"]))


def _protocol(dataset: Dataset) -> ProbeProtocol:
    stored = dataset.meta.get("protocol")
    return ProbeProtocol.from_dict(stored) if isinstance(stored, Mapping) else ProbeProtocol()


def _ratio(protocol: ProbeProtocol) -> float:
    return protocol.stream_rate_hz / protocol.sample_rate_hz


def _window_end(j: np.ndarray | int, ratio: float) -> np.ndarray:
    """Step count from a take's start to the end of its window ``j`` (the tiling of ``sim.protocol``)."""
    return np.floor((np.asarray(j) + 1) * ratio + 1e-9).astype(np.int64)


def _window_index(offset: int, ratio: float) -> int | None:
    """The window ``j`` that ends ``offset`` steps into its take, or None when no window ends there."""
    j = int(round(offset / ratio)) - 1
    return j if j >= 0 and int(_window_end(j, ratio)) == offset else None


def _trace_steps(trace: Mapping[str, np.ndarray], stream_rate_hz: float) -> np.ndarray:
    """Each trace row's step count at its end (``time_s · stream rate``, the clock the samples use)."""
    return np.rint(np.asarray(trace["time_s"], dtype=np.float64) * stream_rate_hz).astype(np.int64)


def _takes_from_sample_clock(time_s: np.ndarray, sample_rate_hz: float) -> tuple[np.ndarray, np.ndarray] | None:
    """Take number and frame index of samples timed ``k / sample rate``, or None when they are not."""
    ticks = np.asarray(time_s, dtype=np.float64) * sample_rate_hz
    whole = np.rint(ticks)
    if not np.allclose(ticks, whole, rtol=0.0, atol=1e-6):
        return None
    tick = whole.astype(np.int64)
    take = np.concatenate([[0], np.cumsum(np.diff(tick) != 1)]).astype(np.int64)
    first_of_take = np.r_[0, np.flatnonzero(np.diff(take)) + 1]
    return take, tick - tick[first_of_take][take]


def _grid_windows(ends: list[int], ratio: float) -> list[int] | None:
    """Window indices of ``ends`` as one take whose first window is ``ends[0]``, or None if they are not."""
    start = ends[0] - int(_window_end(0, ratio))
    windows = [0]
    for end in ends[1:]:
        j = _window_index(end - start, ratio)
        if j is None or j <= windows[-1]:
            return None
        windows.append(j)
    return windows


#: Samples before an off-grid one that may still belong to the next take (a take that ended 0 or 1 step
#: past a window boundary puts the next take's first windows on the old take's grid for a sample or two).
_GRID_LOOKBACK = 3


def _takes_from_grid(ends: np.ndarray, ratio: float) -> tuple[np.ndarray, np.ndarray]:
    """Take number and window index of each sample end (steps), from the window grid alone.

    A sample off its take's grid starts a new take, which began at the earliest of the last few samples
    from which every sample up to this one lies on one take's grid (starting with its window 0).
    """
    values = [int(e) for e in ends.tolist()]
    take = np.zeros(len(values), dtype=np.int64)
    window = np.zeros(len(values), dtype=np.int64)
    first, current = 0, 0  # the current take's first sample, and its number
    start = values[0] - int(_window_end(0, ratio)) if values else 0
    for k in range(1, len(values)):
        j = _window_index(values[k] - start, ratio)
        if j is not None and j > window[k - 1]:
            take[k], window[k] = current, j
            continue
        current += 1
        earliest = max(k - _GRID_LOOKBACK, first + 1)  # the old take keeps at least its first sample
        first, fitted = k, [0]
        for m in range(earliest, k):
            candidate = _grid_windows(values[m : k + 1], ratio)
            if candidate is not None:
                first, fitted = m, candidate
                break
        take[first : k + 1] = current
        window[first : k + 1] = fitted
        start = values[first] - int(_window_end(0, ratio))
    return take, window


def _takes_from_trace(
    ends: np.ndarray, trace: Mapping[str, np.ndarray], ratio: float, rate_hz: float
) -> tuple[np.ndarray, np.ndarray]:
    """Take number and window index of each sample end, from the trace's per-step ``take`` column."""
    steps = _trace_steps(trace, rate_hz)
    rows = np.searchsorted(steps, ends)
    if np.any(rows >= len(steps)) or np.any(steps[np.minimum(rows, len(steps) - 1)] != ends):
        raise Invalid("a sample ends outside its take's trace", field="trace.time_s", allowed="the 1 kHz clock")
    trace_take = np.asarray(trace["take"]).astype(np.int64)
    take = trace_take[rows]
    first_step = {int(t): int(steps[np.argmax(trace_take == t)]) - 1 for t in np.unique(take)}
    window = np.array(
        [_window_index(int(e) - first_step[int(t)], ratio) for e, t in zip(ends, take, strict=True)], dtype=object
    )
    if any(j is None for j in window):
        raise Invalid("a sample is off its take's window grid", field="time_s", allowed="15 Hz windows of a take")
    return take, window.astype(np.int64)


#: Row k: the motion signs (x, z, roll) of class k (row 0 unused); a table, not a call per sample.
_MOTION_SIGNS = np.zeros((max(CLASSES) + 1, 3))
_MOTION_SIGNS[list(CLASSES)] = np.array([motion_of(k) for k in CLASSES], dtype=np.float64).reshape(-1, 3)


def _nominal_action(labels: np.ndarray, protocol: ProbeProtocol) -> np.ndarray:
    """The protocol's nominal command of each class: push ±A mm in x and z, sleeve roll ±φ0 (n, 3).
    ``labels`` are classes 1..18 (a :class:`Dataset` has checked them)."""
    signs = _MOTION_SIGNS[np.asarray(labels, dtype=np.int64)].reshape(-1, 3)
    scale = np.array([protocol.push_amplitude_mm, protocol.push_amplitude_mm, protocol.sleeve_roll_deg])
    return np.asarray(signs * scale)


def _commanded_action(
    ends: np.ndarray, window: np.ndarray, trace: Mapping[str, np.ndarray], ratio: float, rate_hz: float
) -> np.ndarray:
    """Window means of the commanded line offset x, z (mm) and sleeve roll (deg) over each sample's steps."""
    steps = _trace_steps(trace, rate_hz)
    command = np.column_stack(
        [
            np.asarray(trace["line_offset_m"])[:, 0] * 1000.0,
            np.asarray(trace["line_offset_m"])[:, 2] * 1000.0,
            np.degrees(np.asarray(trace["sleeve_roll_rad"])),
        ]
    )
    csum = np.vstack([np.zeros((1, 3)), np.cumsum(command, axis=0)])
    lengths = _window_end(window, ratio) - np.where(window > 0, _window_end(window - 1, ratio), 0)
    stop = np.searchsorted(steps, ends) + 1
    start = stop - lengths
    if np.any(start < 0) or np.any(steps[start] != ends - lengths + 1):
        raise Invalid("a sample's window is not in the trace", field="trace.time_s", allowed="the whole take")
    return np.asarray((csum[stop] - csum[start]) / lengths[:, None])


def _recording_groups(dataset: Dataset) -> list[tuple[str, np.ndarray]]:
    """Rows of each recording, recordings in order of first appearance, rows in time order."""
    if len(dataset) == 0:
        return []
    # One sort, not a scan of every row per recording (that was quadratic: ~25 s for 500 000 samples
    # of 300-sample recordings). lexsort is stable: equal times keep their row order.
    _, first, inverse = np.unique(dataset.recording, return_index=True, return_inverse=True)
    rank = np.empty(first.size, dtype=np.int64)
    rank[np.argsort(first, kind="stable")] = np.arange(first.size)
    group = rank[inverse.ravel()]
    order = np.lexsort((dataset.time_s, group))
    starts = np.concatenate([[0], np.flatnonzero(np.diff(group[order])) + 1])
    return [
        (str(dataset.recording[order[start]]), order[start:stop])
        for start, stop in zip(starts, [*starts[1:], len(order)], strict=True)
    ]


def _has_takes(trace: Mapping[str, np.ndarray] | None) -> bool:
    return trace is not None and "take" in trace


def _has_command(trace: Mapping[str, np.ndarray] | None) -> bool:
    return trace is not None and "line_offset_m" in trace and "sleeve_roll_rad" in trace


def build_frames(
    dataset: Dataset,
    traces: Mapping[str, Mapping[str, np.ndarray]] | None = None,
    *,
    dataset_id: str | None = None,
    progress: ProgressFn | None = None,
) -> ExportTable:
    """The 15 Hz frames of ``dataset``; ``traces[recording id]`` (1 kHz arrays) give the commanded action.

    Without a trace the action is the class's nominal command (``EpisodeInfo.action_source == "nominal"``).
    Raises :class:`~server.errors.Invalid` (field ``trace.time_s``) when a trace does not cover its samples.
    """
    traces = traces or {}
    protocol = _protocol(dataset)
    ratio, rate_hz = _ratio(protocol), protocol.stream_rate_hz
    groups = _recording_groups(dataset)
    rows_out: list[np.ndarray] = []
    action_out: list[np.ndarray] = []
    episodes: list[EpisodeInfo] = []
    cursor = 0
    for done, (recording, in_time_order) in enumerate(groups):
        trace = traces.get(recording)
        measured = str(dataset.source[in_time_order[0]]) == "measured"
        # Virtual samples have no takes: one episode per class, in the recording's order within it.
        rows = in_time_order if measured else in_time_order[np.argsort(dataset.y[in_time_order], kind="stable")]
        ends = np.rint(dataset.time_s[rows] * rate_hz).astype(np.int64)
        if not measured:
            take = dataset.y[rows].astype(np.int64)
            first_of_class = np.r_[0, np.flatnonzero(np.diff(take)) + 1]
            counts = np.diff(np.r_[first_of_class, len(rows)])
            window = np.arange(len(rows), dtype=np.int64) - np.repeat(first_of_class, counts)
        elif _has_takes(trace):
            take, window = _takes_from_trace(ends, trace, ratio, rate_hz)  # type: ignore[arg-type]
        else:
            on_sample_clock = _takes_from_sample_clock(dataset.time_s[rows], protocol.sample_rate_hz)
            take, window = on_sample_clock if on_sample_clock is not None else _takes_from_grid(ends, ratio)
        if measured and _has_command(trace):
            action = _commanded_action(ends, window, trace, ratio, rate_hz)  # type: ignore[arg-type]
            action_source = "commanded"
        else:
            action = _nominal_action(dataset.y[rows], protocol)
            action_source = "nominal"
        breaks = np.flatnonzero((np.diff(take) != 0) | (np.diff(window) != 1)) + 1
        starts = np.concatenate([[0], breaks]).astype(np.int64)
        lengths = np.diff(np.append(starts, len(rows))).tolist()
        # Python values per episode, gathered once: a dataset may hold one episode per sample.
        firsts = rows[starts]
        per_episode = zip(
            lengths,
            dataset.line[firsts].tolist(),
            dataset.case[firsts].tolist(),
            take[starts].tolist(),
            window[starts].tolist(),
            dataset.source[firsts].tolist(),
            strict=True,
        )
        for length, line, case, take_index, first_window, source in per_episode:
            episodes.append(
                EpisodeInfo(
                    index=len(episodes),
                    start=cursor,
                    stop=cursor + length,
                    recording=recording,
                    line=line,
                    case=case,
                    take=take_index,
                    first_window=first_window,
                    source=source,
                    action_source=action_source,
                )
            )
            cursor += length
        rows_out.append(rows)
        action_out.append(action)
        if progress is not None:
            progress(done + 1, len(groups))
    rows = np.concatenate(rows_out)
    labels = dataset.y[rows].astype(np.int64)
    columns = {
        "observation.state": dataset.X[rows].astype(np.float32),
        "action": np.concatenate(action_out).astype(np.float32),
        "contact_class": labels,
        "label_audit_flagged": dataset.flagged[rows].astype(np.int64),
        "time_in_recording_s": dataset.time_s[rows].astype(np.float32),
    }
    features = {
        "observation.state": Feature(
            "float32", (5,), tuple(FEATURE_NAMES), "15 Hz window mean of the wrist wrench (N, N·m)"
        ),
        "action": Feature(
            "float32",
            (3,),
            ACTION_NAMES_FRAMES,
            "operator's command over the window: mean line-centre offset x, z (mm) and sleeve roll (deg)",
        ),
        "contact_class": Feature("int64", (1,), TASKS, "contact class 1..18; names[k - 1] describes class k"),
        "label_audit_flagged": Feature("int64", (1,), None, "1 when the label audit flagged the sample"),
        "time_in_recording_s": Feature("float32", (1,), None, "window end time on the recording's clock, s"),
    }
    table = _finish("frames", protocol.sample_rate_hz, columns, features, episodes, labels, dataset, dataset_id)
    return replace(table, dataset_rows=rows)


def _raw_takes(
    trace: Mapping[str, np.ndarray], dataset: Dataset, rows: np.ndarray, ratio: float, rate_hz: float
) -> np.ndarray:
    """Take number of each trace step: the trace's own column, else from the samples' window grid."""
    if _has_takes(trace):
        return np.asarray(trace["take"]).astype(np.int64)
    steps = _trace_steps(trace, rate_hz)
    ends = np.rint(dataset.time_s[rows] * rate_hz).astype(np.int64)
    take, window = _takes_from_grid(ends, ratio)
    first = np.flatnonzero(np.r_[True, np.diff(take) != 0])
    starts = ends[first] - _window_end(window[first], ratio)
    which = np.clip(np.searchsorted(starts, steps - 1, side="right") - 1, 0, len(first) - 1)
    return take[first][which]


def build_raw(
    dataset: Dataset,
    traces: Mapping[str, Mapping[str, np.ndarray]],
    *,
    dataset_id: str | None = None,
    progress: ProgressFn | None = None,
) -> ExportTable:
    """The 1 kHz record of every measured recording of ``dataset`` (``traces[recording id]``).

    Raises :class:`~server.errors.Invalid` (field ``rate``) when a measured recording has no trace.
    """
    protocol = _protocol(dataset)
    ratio, rate_hz = _ratio(protocol), protocol.stream_rate_hz
    groups = [(r, rows) for r, rows in _recording_groups(dataset) if str(dataset.source[rows[0]]) == "measured"]
    missing = [r for r, _ in groups if r not in traces]
    if not groups or missing:
        raise Invalid(
            f"no 1 kHz trace for {missing[0] if missing else 'a measured recording'}",
            field="rate",
            allowed="frames, or raw for datasets whose measured recordings kept their traces",
        )
    keys = set.intersection(*(set(traces[r]) for r, _ in groups))
    parts: dict[str, list[np.ndarray]] = {}
    episodes: list[EpisodeInfo] = []
    labels_out = []
    cursor = 0
    for done, (recording, rows) in enumerate(groups):
        trace = traces[recording]
        n = len(trace["time_s"])
        take = _raw_takes(trace, dataset, rows, ratio, rate_hz)
        steps = _trace_steps(trace, rate_hz)
        breaks = np.flatnonzero((np.diff(take) != 0) | (np.diff(steps) != 1)) + 1
        label = int(dataset.y[rows[0]])
        first = rows[0]
        for segment in np.split(np.arange(n), breaks):
            if not len(segment):
                continue
            episodes.append(
                EpisodeInfo(
                    index=len(episodes),
                    start=cursor,
                    stop=cursor + len(segment),
                    recording=recording,
                    line=str(dataset.line[first]),
                    case=int(dataset.case[first]),
                    take=int(take[segment[0]]),
                    first_window=0,
                    source="measured",
                    action_source="commanded" if _has_command(trace) else "nominal",
                )
            )
            cursor += len(segment)
        roll_deg = (
            np.degrees(np.asarray(trace["sleeve_roll_rad"], dtype=np.float64))
            if "sleeve_roll_rad" in keys
            else np.full(n, protocol.case(int(dataset.case[first])).sleeve_roll_deg)
        )
        state = [np.asarray(trace["wrench"], dtype=np.float64)]
        if "tip_pos_m" in keys:
            state.append(np.asarray(trace["tip_pos_m"], dtype=np.float64) * 1000.0)
        if "insertion_depth_m" in keys:
            state.append(np.asarray(trace["insertion_depth_m"], dtype=np.float64).reshape(n, 1) * 1000.0)
        parts.setdefault("observation.state", []).append(np.hstack(state))
        command = np.asarray(trace["line_offset_m"], dtype=np.float64) * 1000.0
        parts.setdefault("action", []).append(np.column_stack([command, roll_deg]))
        parts.setdefault("time_in_recording_s", []).append(np.asarray(trace["time_s"], dtype=np.float64))
        labels_out.append(np.full(n, label, dtype=np.int64))
        if progress is not None:
            progress(done + 1, len(groups))
    state_names = WRENCH_NAMES + (TIP_NAMES if "tip_pos_m" in keys else ())
    state_names += ("insertion_depth_mm",) if "insertion_depth_m" in keys else ()
    labels = np.concatenate(labels_out)
    columns: dict[str, np.ndarray] = {
        "observation.state": np.concatenate(parts["observation.state"]).astype(np.float32),
        "action": np.concatenate(parts["action"]).astype(np.float32),
        "contact_class": labels,
        "time_in_recording_s": np.concatenate(parts["time_in_recording_s"]).astype(np.float32),
    }
    features = {
        "observation.state": Feature(
            "float32",
            (len(state_names),),
            state_names,
            "1 kHz wrist wrench (N, N·m), measured tip position (mm) and insertion depth (mm)",
        ),
        "action": Feature(
            "float32",
            (4,),
            ACTION_NAMES_RAW,
            "operator's command at each step: line-centre offset x, y, z (mm) and sleeve roll (deg)",
        ),
        "contact_class": Feature("int64", (1,), TASKS, "contact class 1..18 of the take (its probe case)"),
        "time_in_recording_s": Feature("float32", (1,), None, "step end time on the recording's clock, s"),
    }
    return _finish("raw", rate_hz, columns, features, episodes, labels, dataset, dataset_id)


def _finish(
    rate: str,
    fps: float,
    columns: dict[str, np.ndarray],
    features: dict[str, Feature],
    episodes: list[EpisodeInfo],
    labels: np.ndarray,
    dataset: Dataset,
    dataset_id: str | None,
) -> ExportTable:
    """Add LeRobot's bookkeeping columns (timestamps exactly ``frame_index / fps``) and the provenance."""
    n = len(labels)
    frame_index = np.zeros(n, dtype=np.int64)
    episode_index = np.zeros(n, dtype=np.int64)
    # Vectorised over episodes (there may be one per frame): each frame's position, episode and offset.
    starts = np.array([e.start for e in episodes], dtype=np.int64)
    lengths = np.array([e.length for e in episodes], dtype=np.int64)
    offsets = np.arange(int(lengths.sum()), dtype=np.int64) - np.repeat(np.cumsum(lengths) - lengths, lengths)
    positions = np.repeat(starts, lengths) + offsets
    frame_index[positions] = offsets
    episode_index[positions] = np.repeat(np.array([e.index for e in episodes], dtype=np.int64), lengths)
    if not math.isclose(fps, round(fps)):
        raise Invalid(f"{fps} frames per second", field="protocol.sample_rate_hz", allowed="a whole number")
    columns = {
        **columns,
        "timestamp": (frame_index / float(fps)).astype(np.float32),
        "frame_index": frame_index,
        "episode_index": episode_index,
        "index": np.arange(n, dtype=np.int64),
        "task_index": labels - 1,
    }
    bookkeeping = {
        "timestamp": Feature("float32", (1,), None, "frame_index / fps, s"),
        "frame_index": Feature("int64", (1,), None, "frame within its episode"),
        "episode_index": Feature("int64", (1,), None, "episode (one continuous take)"),
        "index": Feature("int64", (1,), None, "frame within the dataset"),
        "task_index": Feature("int64", (1,), None, "row of meta/tasks.parquet (contact class - 1)"),
    }
    return ExportTable(
        rate=rate,
        fps=float(round(fps)),
        columns=columns,
        features={**features, **bookkeeping},
        episodes=tuple(episodes),
        provenance=provenance(dataset, rate=rate, fps=float(round(fps)), dataset_id=dataset_id),
    )


def build(
    dataset: Dataset,
    rate: str,
    traces: Mapping[str, Mapping[str, np.ndarray]] | None = None,
    *,
    dataset_id: str | None = None,
    progress: ProgressFn | None = None,
) -> ExportTable:
    """The table of ``rate`` (one of :data:`RATES`)."""
    if rate == "frames":
        return build_frames(dataset, traces, dataset_id=dataset_id, progress=progress)
    if rate == "raw":
        return build_raw(dataset, traces or {}, dataset_id=dataset_id, progress=progress)
    raise Invalid(f"unknown rate {rate!r}", field="rate", allowed=", ".join(RATES))
