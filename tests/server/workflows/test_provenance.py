"""The environment a report records: the versions actually imported and this machine's CPU."""

import platform

import mujoco
import numpy as np

from server.workflows.provenance import NUMERIC_PACKAGES, environment


def test_environment_names_the_imported_versions_and_the_machine():
    env = environment()
    assert env["packages"]["numpy"] == np.__version__
    assert env["packages"]["mujoco"] == mujoco.__version__
    assert set(env["packages"]) == set(NUMERIC_PACKAGES)
    assert env["python"] == platform.python_version() and env["machine"] == platform.machine()
    assert env["cpu"] and all(isinstance(name, str) for name in env["simd"])
