"""The Fig. 14 analogue plot (learning/fuzzy/plot.py)."""

from __future__ import annotations

import numpy as np
import pytest

from learning.errors import InvalidInputError
from learning.fuzzy import FuzzyRuleBase, plot_membership_functions
from tests.learning.fuzzy_data import synthetic_probe

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def rule_base():
    return FuzzyRuleBase.from_measurements(*synthetic_probe(60, rng=41))


def test_plot_writes_a_png_of_rule_7(rule_base, tmp_path):
    path = plot_membership_functions(rule_base, tmp_path / "fig14.png")
    assert path == tmp_path / "fig14.png"
    data = path.read_bytes()
    assert data.startswith(PNG_SIGNATURE) and len(data) > 20_000
    assert [p.name for p in tmp_path.iterdir()] == ["fig14.png"]


def test_plot_of_a_given_sample_and_rule(rule_base, tmp_path):
    X, y = synthetic_probe(5, rng=42)
    sample = X[np.flatnonzero(y == 12)[0]]
    path = plot_membership_functions(rule_base, tmp_path / "rule12.png", label=12, sample=sample)
    assert path.read_bytes().startswith(PNG_SIGNATURE)


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"label": 19}, "label"),
        ({"label": "7"}, "label"),
        ({"label": True}, "label"),
        ({"sample": np.ones((2, 5))}, "sample"),
    ],
)
def test_plot_rejects_a_bad_rule_or_sample(rule_base, tmp_path, kwargs, field):
    with pytest.raises(InvalidInputError) as err:
        plot_membership_functions(rule_base, tmp_path / "x.png", **kwargs)
    assert err.value.field == field
    assert not (tmp_path / "x.png").exists()
