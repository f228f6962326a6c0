"""Every packaged FMU (and the SSP's copies) carries the binaries of every platform that
``cargo xtask fmu`` built, and fmpy validates each and reports those platforms.

``cargo xtask test`` sets ``FMU_PLATFORMS`` to the platforms it built (linux64,win64 on
this CI); run by hand, the default is the same pair.
"""

from __future__ import annotations

import os
import zipfile
from pathlib import Path

import pytest
from fmpy import supported_platforms
from fmpy.validation import validate_fmu

WANT = sorted(os.environ.get("FMU_PLATFORMS", "linux64,win64").split(","))
EXT = {"linux64": "so", "win64": "dll", "darwin64": "dylib"}
MODELS = ["WheelsetBogie", "TractionDrive", "TractionControl"]


@pytest.fixture(scope="module")
def fmu_dir(fmu_path: Path) -> Path:
    return fmu_path.parent


@pytest.mark.parametrize("model", MODELS)
def test_fmpy_validates_and_reports_every_platform(fmu_dir: Path, model: str) -> None:
    path = fmu_dir / f"{model}.fmu"
    assert validate_fmu(str(path)) == []
    assert sorted(p for p in supported_platforms(str(path)) if p != "c-code") == WANT
    with zipfile.ZipFile(path) as z:
        names = set(z.namelist())
    for platform in WANT:
        assert f"binaries/{platform}/{model}.{EXT[platform]}" in names
    # The test-only Wine stand-in must never ship.
    assert not any("bcryptprimitives" in n.lower() for n in names)


def test_the_ssp_carries_the_multi_platform_fmus(fmu_dir: Path, tmp_path: Path) -> None:
    with zipfile.ZipFile(fmu_dir / "WheelsetDrive.ssp") as z:
        for model in MODELS:
            packed = tmp_path / f"{model}.fmu"
            packed.write_bytes(z.read(f"resources/{model}.fmu"))
            assert packed.read_bytes() == (fmu_dir / f"{model}.fmu").read_bytes()
            assert sorted(p for p in supported_platforms(str(packed)) if p != "c-code") == WANT
