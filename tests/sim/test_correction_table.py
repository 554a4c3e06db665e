"""The correction table: restoring rows, the confusion-weighted table, validation and round trip."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim.contact_state import MOTIONS
from sim.correction_table import CorrectionTable
from sim.errors import InvalidParameterError


def test_restoring_rows_move_against_the_class_motion():
    table = CorrectionTable.restoring(step_x_mm=0.4, step_z_mm=0.2, step_roll_deg=0.1)
    np.testing.assert_allclose(np.array(table.rows), -MOTIONS * np.array([0.4, 0.2, 0.1]))
    dx, dz, droll = table.increment(np.int64(17))  # +x, +z, roll +
    assert (dx, dz) == pytest.approx((-0.0004, -0.0002)) and droll == pytest.approx(-math.radians(0.1))


def test_confusion_table_weights_the_correction_by_the_posterior():
    confusion = np.eye(18) * 10
    # true class 10 (0, 0, roll −) is predicted as 9 (0, 0, roll +) 10 times out of 20 predictions of 9
    confusion[9, 8] = 10
    table = CorrectionTable.from_confusion(confusion, step_x_mm=0.4, step_z_mm=0.2, step_roll_deg=0.1)
    plain = CorrectionTable.restoring(step_x_mm=0.4, step_z_mm=0.2, step_roll_deg=0.1)
    np.testing.assert_allclose(table.rows[8], (0.0, 0.0, 0.0), atol=1e-12)  # roll evidence cancels
    for k in range(18):
        if k != 8:
            np.testing.assert_allclose(table.rows[k], plain.rows[k])
    never = np.eye(18) * 5
    never[:, 3] = 0
    np.testing.assert_allclose(CorrectionTable.from_confusion(never).rows[3], CorrectionTable.restoring().rows[3])


def test_round_trip_through_a_dict():
    table = CorrectionTable.restoring(step_x_mm=0.7)
    assert CorrectionTable.from_dict(table.to_dict()) == table


@pytest.mark.parametrize(
    "call, field",
    [
        (lambda: CorrectionTable(rows=((0.0, 0.0, 0.0),) * 17), "rows"),
        (lambda: CorrectionTable(rows=((9.0, 0.0, 0.0),) * 18), "rows"),
        (lambda: CorrectionTable.from_confusion(np.ones((3, 3))), "confusion"),
        (lambda: CorrectionTable.from_dict({"rows": [], "extra": 1}), "correction_table"),
        (lambda: CorrectionTable.restoring().increment(19), "label"),
    ],
)
def test_bad_tables_name_the_field(call, field):
    with pytest.raises(InvalidParameterError) as err:
        call()
    assert err.value.field == field and err.value.allowed
