"""Test harness: keeps DDS on this machine and gives each xdist worker its own ROS domain."""

from __future__ import annotations

import os

import numpy as np
import pytest


def _isolate_dds() -> None:
    worker = os.environ.get("PYTEST_XDIST_WORKER", "gw0")
    index = int("".join(ch for ch in worker if ch.isdigit()) or 0)
    os.environ["FASTDDS_BUILTIN_TRANSPORTS"] = "SHM"
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.environ["ROS_LOCALHOST_ONLY"] = "1"
    # REPHO_TEST_DOMAIN_BASE: another base for test runs that share this machine at the same time
    os.environ["ROS_DOMAIN_ID"] = str(int(os.environ.get("REPHO_TEST_DOMAIN_BASE", "60")) + index)
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    os.environ.setdefault("MPLBACKEND", "Agg")


_isolate_dds()


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(1234)


@pytest.fixture
def box_sequence():
    """A 20-frame sequence: the mean-shape body standing, a 30 cm box on the floor in front."""
    from test.fixtures import standing_box_sequence

    return standing_box_sequence(20)
