"""Shared pytest fixtures for the FMU tests.

The FMU under test is :func:`wheelsetbogie.paths.default_fmu_path` (``$WHEELSET_FMU``,
which ``cargo xtask test`` sets, or the one ``cargo xtask fmu`` builds); the partner
FMUs and the SSP lie beside it. A missing FMU is an error, not a skip.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
from wheelsetbogie import paths
from wheelsetbogie.fmu import ExtractedFmu, description


@pytest.fixture(scope="session")
def fmu_path() -> Path:
    """Absolute path of the FMU under test; fails clearly if it has not been built."""
    path = paths.default_fmu_path()
    if not path.is_file():
        pytest.fail(
            f"WheelsetBogie FMU not found at {path}. Build it first with `cargo xtask fmu` "
            "(from the repository root), or set WHEELSET_FMU to the path of an existing "
            "WheelsetBogie.fmu.",
            pytrace=False,
        )
    return path.resolve()


@pytest.fixture(scope="session")
def model_description(fmu_path: Path) -> Any:
    """The FMU's parsed modelDescription.xml (fmpy ModelDescription)."""
    return description(fmu_path)


@pytest.fixture(scope="session")
def fmu(fmu_path: Path, tmp_path_factory: pytest.TempPathFactory) -> ExtractedFmu:
    """The FMU extracted once per session: makes and drives its FMU2Slave instances."""
    return ExtractedFmu.extract(fmu_path, tmp_path_factory.mktemp("fmu"))


@pytest.fixture(scope="session")
def fmu_dir(fmu: ExtractedFmu) -> Path:
    """The directory of the extracted FMU."""
    return fmu.unzip_dir


@pytest.fixture(scope="session")
def partner_paths(fmu_path: Path) -> dict[str, Path]:
    """Model identifier -> path of each partner FMU, packaged beside WheelsetBogie.fmu."""
    found = {name: paths.component_fmu(fmu_path.parent, name) for name in paths.PARTNERS}
    missing = [str(p) for p in found.values() if not p.is_file()]
    if missing:
        pytest.fail(
            f"partner FMUs not found: {', '.join(missing)}. `cargo xtask fmu` packages them "
            "next to WheelsetBogie.fmu.",
            pytrace=False,
        )
    return found
