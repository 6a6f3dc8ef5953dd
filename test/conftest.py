"""Shared fixtures: DDS kept on this machine, a ROS domain per session, a context per test.

Environment first, at import time, before anything initialises rclpy:
- ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST unless the user chose otherwise, so no test
  traffic leaves loopback;
- a ROS_DOMAIN_ID of this session's own (claimed with `ac_common.domains`, or
  AC_TEST_DOMAIN_ID), so two test sessions on one machine never hear each other.
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path
from typing import Callable

import pytest

REPO_ROOT = Path(__file__).resolve().parent.parent

if str(REPO_ROOT) not in sys.path:
    sys.path.insert(0, str(REPO_ROOT))

from ac_common.domains import claim_domains  # noqa: E402

os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
# A domain no other session or run of this project holds, kept until the session ends.
os.environ['ROS_DOMAIN_ID'] = os.environ.get('AC_TEST_DOMAIN_ID') or str(claim_domains(1)[0])
# Subprocesses started by tests import the work tree, installed or not.
os.environ['PYTHONPATH'] = os.pathsep.join(
    p for p in (str(REPO_ROOT), os.environ.get('PYTHONPATH', '')) if p)


def pytest_report_header(config):
    return (f"ROS_DOMAIN_ID={os.environ['ROS_DOMAIN_ID']} "
            f"ROS_AUTOMATIC_DISCOVERY_RANGE={os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE']}")


@pytest.fixture
def ros_context():
    """A fresh, initialised rclpy Context, shut down after the test."""
    rclpy = pytest.importorskip('rclpy')
    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        yield context
    finally:
        rclpy.try_shutdown(context=context)


@pytest.fixture
def executor(ros_context):
    """The executor the nodes use (EventsExecutor, driven by spin_once), torn down after."""
    from rclpy.experimental import EventsExecutor
    ex = EventsExecutor(context=ros_context)
    try:
        yield ex
    finally:
        for node in list(ex.get_nodes()):
            ex.remove_node(node)
            node.destroy_node()
        ex.shutdown()


def spin_until(executor, condition: Callable[[], bool], timeout_sec: float) -> bool:
    """Spin until `condition()` holds or the deadline passes; returns whether it held."""
    deadline = time.monotonic() + timeout_sec
    while not condition():
        if time.monotonic() > deadline:
            return False
        executor.spin_once(timeout_sec=0.05)
    return True


@pytest.fixture
def spin():
    return spin_until
