"""``bench_sim --mj-stages``: MuJoCo's stage timers are read per ``mj_step`` and averaged per step."""

from __future__ import annotations

import mujoco

from benchmarks.bench_sim import _MJ_STEP, MJ_TIMERS, _mj_stage_clock

BOX_ON_FLOOR = """<mujoco><worldbody><geom type="plane" size="1 1 0.1"/>
<body pos="0 0 0.05"><freejoint/><geom type="box" size="0.05 0.05 0.05"/></body></worldbody></mujoco>"""


def test_the_stage_clock_counts_every_step_and_its_stages_nest():
    model = mujoco.MjModel.from_xml_string(BOX_ON_FLOOR)
    data = mujoco.MjData(model)
    with _mj_stage_clock() as clock:
        for _ in range(200):
            mujoco.mj_step(model, data)
    assert mujoco.mj_step is _MJ_STEP  # the real mj_step is back after the block
    summary = clock.summary()
    assert summary["steps"] == 200
    assert set(MJ_TIMERS) <= set(summary)
    assert summary["step"] > 0
    # Stages nest: a step contains forward, forward contains position and the solve, position the collision.
    assert summary["step"] >= summary["forward"] >= summary["position"] >= summary["collision"]
    assert summary["forward"] >= summary["constraint_solve"]
    assert summary["ncon"] >= 1.0  # the resting box touches the floor with at least one contact
