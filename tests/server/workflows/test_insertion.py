"""run_insertions: several models from one start share their physics and still equal separate runs bit for bit."""

import numpy as np
import pytest

from server.workflows.insertion import run_insertion, run_insertions
from sim import PAPER_CONDITIONS, Episode, get_line


class _Constant:
    """Always the same contact class."""

    def __init__(self, label: int) -> None:
        self.label = label

    def predict(self, X):
        return np.full(len(X), self.label)


class _BySign:
    """The class from the signs of the window's Fx and Fz (x−/x+ and z−/z+ of the roll-+ cases 1..4)."""

    def predict(self, X):
        X = np.asarray(X)
        return 1 + (X[:, 0] > 0).astype(int) + 2 * (X[:, 2] > 0).astype(int)


def _same_result(a, b) -> bool:
    scalars = ("success", "event", "insertion_time_s", "final_depth_m", "max_force_N", "timeline", "decisions")
    if any(getattr(a, name) != getattr(b, name) for name in scalars):
        return False
    return a.trace.keys() == b.trace.keys() and all(np.array_equal(a.trace[k], b.trace[k]) for k in a.trace)


@pytest.mark.parametrize("condition", [2, 3])
def test_shared_runs_equal_separate_runs_and_simulate_the_common_steps_once(condition):
    line, start = get_line("A"), PAPER_CONDITIONS[condition]
    models = [_Constant(5), _BySign(), _Constant(5), _Constant(14)]
    kwargs = {"seed": 1003, "max_time_s": 4.0, "trace_every": 1}
    alone = [run_insertion(model, line, start, **kwargs) for model in models]
    episode = Episode(line, start, seed=1003)
    calls = 0
    step = episode.step

    def counted(command):
        nonlocal calls
        calls += 1
        return step(command)

    episode.step = counted
    shared = run_insertions(models, line, start, episode=episode, **kwargs)
    assert [r.event for r in shared] == [r.event for r in alone]
    assert all(_same_result(a, b) for a, b in zip(alone, shared, strict=True))
    separate = sum(len(r.trace["time_s"]) for r in alone)
    # The two identical models never part, and all four share the approach before the first decision.
    assert calls <= separate - len(alone[0].trace["time_s"])
    assert len({len(r.trace["time_s"]) for r in alone}) > 1  # and the others do part: the forks were exercised


def test_one_model_runs_as_run_insertion():
    line, start = get_line("B"), PAPER_CONDITIONS[1]
    (shared,) = run_insertions([_BySign()], line, start, seed=1001, max_time_s=2.0)
    assert _same_result(run_insertion(_BySign(), line, start, seed=1001, max_time_s=2.0), shared)
