"""Fixtures of the Python module's tests (ctest runs them: Python.Pytest, python/CMakeLists.txt).

Run by hand: PYTHONPATH=build/python /usr/bin/python3 -m pytest tests/python
"""
import os
import pathlib

import pytest

import diffusolve
from diffusolve import _paths

BUILD_DIR = pathlib.Path(os.environ.get("DS_BUILD_DIR") or pathlib.Path(_paths.plugin_dir).parent)
SOURCE_DIR = pathlib.Path(os.environ.get("DS_SOURCE_DIR")
                          or pathlib.Path(__file__).resolve().parents[2])
SHIPPED_TASKS = ["two_car", "quadrotor", "cr3bp"]


@pytest.fixture(scope="session")
def two_car():
    return diffusolve.Task("two_car")


@pytest.fixture(scope="session")
def dsrun():
    path = BUILD_DIR / "dsrun"
    if not path.exists():
        pytest.fail("no dsrun at %s (build it, or set DS_BUILD_DIR)" % path)
    return str(path)


@pytest.fixture
def torch():
    """PyTorch, or the test is SKIPPED where it cannot be imported."""
    return pytest.importorskip("torch", reason="PyTorch is not importable (python3-torch)")
