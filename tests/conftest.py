"""Fixtures shared by every test: the real datasets, and an isolated node graph per test."""

from __future__ import annotations

from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED_DATA = (REPO / ".." / "shared" / "data").resolve()


@pytest.fixture(scope="session")
def shared_data() -> Path:
    """``../shared/data`` from the repo root; the test is skipped when it is absent."""
    if not SHARED_DATA.is_dir():
        pytest.skip(f"real datasets not found at {SHARED_DATA}")
    return SHARED_DATA


@pytest.fixture(autouse=True)
def isolated_graph(tmp_path_factory, monkeypatch) -> Path:
    """Every test gets its own discovery directory, inherited by the processes it starts,
    so tests never see each other's nodes (nor a graph the developer is running)."""
    graph_dir = tmp_path_factory.mktemp("graph")
    monkeypatch.setenv("DEPTHPUPPET_GRAPH_DIR", str(graph_dir))
    return graph_dir


@pytest.fixture(scope="session")
def repo_root() -> Path:
    return REPO
