from __future__ import annotations

import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
# the real MovingAI maps live in the shared folder beside the checkout (CI lays it there too)
MAPS = Path(os.environ.get("VAH_MAPS_DIR", ROOT.parent / "shared" / "maps"))


@pytest.fixture(scope="session")
def maps_dir() -> Path:
    assert MAPS.exists(), f"the shared benchmark maps are expected at {MAPS} (or set VAH_MAPS_DIR)"
    return MAPS
