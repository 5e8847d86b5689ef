# Shared fixtures of the Python module's tests (ctest: python_tests; PYTHONPATH is the
# module's directory, VSL_SOURCE_DIR the tree, VSL_BINARY the `vsl` executable).
import os
import pathlib

import pytest

SOURCE_DIR = pathlib.Path(
    os.environ.get("VSL_SOURCE_DIR", pathlib.Path(__file__).resolve().parents[2]))
VSL_BINARY = pathlib.Path(os.environ.get("VSL_BINARY", SOURCE_DIR / "build" / "vsl"))
DEFAULT = str(SOURCE_DIR / "configs" / "default.toml")
PLANNER = str(SOURCE_DIR / "configs" / "planner.toml")
# Three control intervals per episode: autoreset is reached in a few steps.
SHORT = {"episode.duration_s": 180.0}


@pytest.fixture(scope="session")
def vsl_binary():
    if not VSL_BINARY.exists():
        pytest.skip(f"no vsl binary at {VSL_BINARY}")
    return str(VSL_BINARY)
