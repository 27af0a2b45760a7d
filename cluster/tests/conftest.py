"""Fixtures: the glimpse binary (GLIMPSE, else the repository's target/debug/glimpse, which
`cargo test` builds) and a LocalCluster of two single-threaded worker processes."""

from __future__ import annotations

import logging
import os
import subprocess
from pathlib import Path

import pytest

from glimpse_cluster.checks import exr_channels, exr_header

CLUSTER_DIR = Path(__file__).resolve().parents[1]
REPO = CLUSTER_DIR.parent


@pytest.fixture(scope="session")
def glimpse() -> str:
    path = Path(os.environ.get("GLIMPSE", REPO / "target/debug/glimpse"))
    if not path.is_file():
        pytest.fail(f"no glimpse binary at {path}: run `cargo build --bin glimpse` or set GLIMPSE")
    return str(path.resolve())


@pytest.fixture(scope="session")
def client():
    from distributed import Client, LocalCluster

    # The workers import glimpse_cluster (the task function and the Task class).
    os.environ["PYTHONPATH"] = os.pathsep.join(
        p for p in (str(CLUSTER_DIR), os.environ.get("PYTHONPATH")) if p)
    cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                           dashboard_address=None, silence_logs=logging.CRITICAL)
    c = Client(cluster)
    c.wait_for_workers(2, timeout=60)
    yield c
    c.close()
    cluster.close()


def render_in_process(glimpse: str, argv: list[str], cwd: Path) -> None:
    """One glimpse command, run here as a user would (one thread: threads do not change
    the image)."""
    subprocess.run([glimpse, *argv, "-t", "1"], cwd=cwd, check=True, capture_output=True)


def assert_same_channels(a: Path, b: Path) -> None:
    """Bit for bit, channel for channel, and the same channel names."""
    ca, cb = exr_channels(a), exr_channels(b)
    assert sorted(ca) == sorted(cb), (a, b)
    for name in ca:
        assert ca[name].dtype == cb[name].dtype and ca[name].shape == cb[name].shape
        # bitwise: glimpse is deterministic for a seed whatever the thread count
        assert ca[name].tobytes() == cb[name].tobytes(), f"{a} vs {b}: channel {name} differs"
    assert len(ca) > 4  # R, G, B, variance and the lpt layers, masks


def header_of(p: Path) -> dict:
    return exr_header(p)
