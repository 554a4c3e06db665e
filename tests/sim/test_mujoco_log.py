"""MuJoCo's warnings reach the ``mujoco`` logger, never a MUJOCO_LOG.TXT in the working directory.

Each case runs in a fresh interpreter: the warning handler is process-wide, and the test process has long
installed it by the time this module runs.
"""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]

DIVERGE = """
import numpy as np
from sim.catalog import get_line
from sim.conditions import InitialCondition
from sim.episode import Episode

ep = Episode(get_line("A"), InitialCondition())
ep.step()
ep.data.qvel[20] = np.nan
print("event", ep.step().event)
"""


def _run(code: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-c", textwrap.dedent(code)],
        cwd=cwd,
        env={"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"},
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )


@pytest.mark.slow
def test_a_diverging_episode_logs_the_warning_and_writes_no_file(tmp_path):
    result = _run(DIVERGE, tmp_path)
    assert result.returncode == 0, result.stderr
    assert "event diverged" in result.stdout
    assert "Nan, Inf or huge value in QVEL" in result.stderr  # logging's last-resort handler: stderr
    assert list(tmp_path.iterdir()) == []


@pytest.mark.slow
def test_a_configured_logger_receives_the_warning(tmp_path):
    code = (
        "import logging\n"
        "records = []\n"
        "class Keep(logging.Handler):\n"
        "    def emit(self, record): records.append(record)\n"
        "logging.getLogger('mujoco').addHandler(Keep())\n"
        "logging.getLogger('mujoco').propagate = False\n"
        + DIVERGE
        + "print('levels', sorted({r.levelname for r in records}), 'count', len(records))\n"
    )
    result = _run(code, tmp_path)
    assert result.returncode == 0, result.stderr
    assert "levels ['WARNING']" in result.stdout and "count 0" not in result.stdout
    assert "QVEL" not in result.stderr  # the application's handler took it
    assert list(tmp_path.iterdir()) == []


@pytest.mark.slow
def test_an_application_handler_installed_first_is_kept(tmp_path):
    code = (
        "import mujoco\n"
        "seen = []\n"
        "mujoco.set_mju_user_warning(seen.append)\n"
        + DIVERGE
        + "from sim.mujoco_log import route_warnings_to_logging\n"
        "print('routed', route_warnings_to_logging(), 'seen', len(seen))\n"
    )
    result = _run(code, tmp_path)
    assert result.returncode == 0, result.stderr
    assert "routed False" in result.stdout and "seen 0" not in result.stdout
    assert list(tmp_path.iterdir()) == []
