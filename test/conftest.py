"""Fixtures shared by every test folder.

A fresh rclpy Context per test, a unique ROS namespace per test (the test
runner also sets a random ROS_DOMAIN_ID per run), the node tests' ``Harness``
(node under test + test node on one executor) and a seeded random generator.
The helper-module folders are put on ``sys.path`` so that ``node_helpers``,
``rel_helpers``, ``fuzz_strategies`` and ``mujoco_models`` import from any folder.
"""

from __future__ import annotations

import os
import sys
import uuid
from pathlib import Path

import numpy as np
import pytest
import rclpy

TEST = Path(__file__).resolve().parent
for _folder in (TEST / "node", TEST / "core", TEST / "reliability"):
    if str(_folder) not in sys.path:
        sys.path.insert(0, str(_folder))


@pytest.fixture
def namespace() -> str:
    return f"/t{os.getpid()}_{uuid.uuid4().hex[:6]}"


@pytest.fixture
def context():
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    try:
        yield ctx
    finally:
        rclpy.try_shutdown(context=ctx)


@pytest.fixture
def harness(context, namespace):
    from node_helpers import Harness

    h = Harness(context, namespace)
    try:
        yield h
    finally:
        h.close()


@pytest.fixture
def rng():
    return np.random.default_rng(20240611)
