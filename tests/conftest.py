import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"


@pytest.fixture
def examples() -> Path:
    return EXAMPLES


def pytest_configure(config):
    os.environ.setdefault("HDF5_USE_FILE_LOCKING", "FALSE")
