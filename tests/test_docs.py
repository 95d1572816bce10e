"""Docs that are generated must be current."""

import runpy
from pathlib import Path

DOCS = Path(__file__).resolve().parents[1] / "docs"


def test_config_reference_is_current():
    mod = runpy.run_path(str(DOCS / "scripts" / "config_reference.py"), run_name="check")
    assert (DOCS / "config.md").read_text() == mod["render"](), (
        "docs/config.md is stale: run python docs/scripts/config_reference.py")
