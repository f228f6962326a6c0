"""Shared pytest fixtures for the WheelsetBogie FMU tests.

The FMU under test is ``$WHEELSET_FMU`` if set, else the one that ``cargo xtask fmu``
builds: ``$CARGO_TARGET_DIR/fmu/WheelsetBogie.fmu`` or ``<repo>/target/fmu/WheelsetBogie.fmu``.
A missing FMU is an error, not a skip.
"""

from __future__ import annotations

import sys
from pathlib import Path

import pytest
from fmpy import extract, read_model_description

PYTHON_DIR = Path(__file__).resolve().parent.parent
if str(PYTHON_DIR) not in sys.path:
    sys.path.insert(0, str(PYTHON_DIR))  # makes python/demo.py importable as `demo`

import demo  # noqa: E402
import fmu_helpers  # noqa: E402


@pytest.fixture(scope="session")
def fmu_path() -> Path:
    """Absolute path of the FMU under test; fails clearly if it has not been built."""
    path = demo.default_fmu_path()
    if not path.is_file():
        pytest.fail(
            f"WheelsetBogie FMU not found at {path}. Build it first with `cargo xtask fmu` "
            "(from the repository root), or set WHEELSET_FMU to the path of an existing "
            "WheelsetBogie.fmu.",
            pytrace=False,
        )
    return path.resolve()


@pytest.fixture(scope="session")
def model_description(fmu_path):
    """The FMU's parsed modelDescription.xml (fmpy ModelDescription)."""
    return read_model_description(str(fmu_path))


@pytest.fixture(scope="session")
def fmu_dir(fmu_path, tmp_path_factory) -> Path:
    """The FMU extracted once per session into a temporary directory."""
    target = tmp_path_factory.mktemp("fmu")
    extract(str(fmu_path), unzipdir=str(target))
    return target


@pytest.fixture(scope="session")
def fmu(fmu_dir, model_description) -> fmu_helpers.FmuUnderTest:
    """Factory for FMU2Slave instances of the extracted FMU, with name -> value reference maps."""
    return fmu_helpers.FmuUnderTest(fmu_dir, model_description)
