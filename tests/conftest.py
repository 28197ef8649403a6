from __future__ import annotations

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
MAPS = ROOT.parent / "shared" / "maps"


@pytest.fixture(scope="session")
def maps_dir() -> Path:
    assert MAPS.exists(), f"the shared benchmark maps are expected at {MAPS}"
    return MAPS
