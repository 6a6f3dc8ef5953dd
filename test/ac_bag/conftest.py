"""Fixtures for the ac_bag tests.

DDS stays on loopback in a private domain; setdefault lets the lead's shared
test/conftest.py (or the caller's environment) choose the values.
"""

import os
import sys
from pathlib import Path

import pytest

os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
os.environ.setdefault('ROS_DOMAIN_ID', '46')

REPO = Path(__file__).resolve().parents[2]
SAMPLES = Path('/work/shared/rosbag2-samples')
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))


@pytest.fixture
def context():
    """A fresh rclpy Context per test, shut down afterwards (rclpy's own test style)."""
    import rclpy
    from rclpy.context import Context
    ctx = Context()
    rclpy.init(context=ctx)
    try:
        yield ctx
    finally:
        rclpy.try_shutdown(context=ctx)


@pytest.fixture
def subprocess_env():
    """Environment for ac_record/ac_replay subprocesses: work tree importable, same DDS domain."""
    env = dict(os.environ)
    env['PYTHONPATH'] = os.pathsep.join(p for p in (str(REPO), env.get('PYTHONPATH')) if p)
    env['PYTHONUNBUFFERED'] = '1'
    return env
