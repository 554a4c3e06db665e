"""Figures of the paper's analogues: the per-case probe statistics behind Fig. 8 for all cases."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from PIL import Image

from learning.dataset import Dataset
from server.workflows.figures import plot_probe_summary, probe_case_statistics
from sim.contact_state import CLASSES


def _dataset(rng: np.random.Generator, labels: np.ndarray, flagged: np.ndarray) -> Dataset:
    X = rng.normal(size=(len(labels), 5)) + labels[:, None]
    return Dataset.from_arrays(X, labels, line="A", recording="rec", flagged=flagged)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**16), n=st.integers(1, 120), flag_rate=st.floats(0.0, 0.6))
def test_statistics_are_those_of_each_class_unflagged_samples(seed, n, flag_rate):
    rng = np.random.default_rng(seed)
    labels = rng.integers(1, len(CLASSES) + 1, size=n)
    flagged = rng.random(n) < flag_rate
    data = _dataset(rng, labels, flagged)
    stats = probe_case_statistics(data)
    for row, label in enumerate(CLASSES):
        x = data.X[(labels == label) & ~flagged]
        assert stats["n"][row] == len(x)
        if len(x):
            np.testing.assert_allclose(stats["mean"][row], x.mean(axis=0))
            np.testing.assert_allclose(stats["std"][row], x.std(axis=0))
            assert np.all(stats["p10"][row] <= stats["p90"][row] + 1e-12)
        else:
            assert np.all(np.isnan(stats["mean"][row]))


def test_the_summary_plot_is_a_png_even_with_missing_cases(tmp_path):
    rng = np.random.default_rng(0)
    labels = np.repeat(np.arange(1, 10), 20)  # cases 10..18 have no samples
    out = plot_probe_summary(_dataset(rng, labels, np.zeros(len(labels), bool)), tmp_path / "cases.png")
    with Image.open(out) as image:
        assert image.format == "PNG" and image.size[0] > 800 and image.size[1] > 800
    assert not list(tmp_path.glob(".*tmp*")), "written atomically"
