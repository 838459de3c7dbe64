from __future__ import annotations

from pathlib import Path

import pytest
from mavlink_rig import Rig


@pytest.fixture
def rig(tmp_path: Path):
    r = Rig(tmp_path)
    yield r
    r.close()
