"""Shared paths for the heatseek Python tests: the repository's bundled fixtures and the
`heatseek` binary (target/release/heatseek, or HEATSEEK_BIN) for comparisons with the CLI."""

import os
import shutil
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[3]
FIXTURES = REPO / "tests" / "data"
POSES = FIXTURES / "poses"
BAD = REPO / "crates" / "mesh" / "tests" / "bad"


@pytest.fixture(scope="session")
def cli() -> str:
    """The heatseek binary; without it the CLI comparisons are skipped, unless
    HEATSEEK_REQUIRE_CLI=1 (as .ci/run sets), where its absence fails them."""
    exe = os.environ.get("HEATSEEK_BIN") or str(REPO / "target" / "release" / "heatseek")
    if not os.access(exe, os.X_OK):
        found = shutil.which("heatseek")
        if found:
            return found
        msg = f"no heatseek binary at {exe} (cargo build --release, or set HEATSEEK_BIN)"
        if os.environ.get("HEATSEEK_REQUIRE_CLI") == "1":
            pytest.fail(msg)
        pytest.skip(msg)
    return exe


@pytest.fixture(scope="session")
def cat_path() -> Path:
    return POSES / "cat" / "cat-reference.ply"
