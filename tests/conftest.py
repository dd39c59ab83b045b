"""Test-session setup: the gate that lets episode tests run until the walker-torque change lands.

Today's robot carries 60 Nms/rad of passive damping on its leg joints (robots/humanoid.py), over the
support scan's MAX_JOINT_DAMPING_NMS_PER_RAD, so the product refuses every episode. The tests that run
episodes are not about that bound: while the robot's damping exceeds it, this session raises the bound
to the robot's value, in this process and (through tests/_until_walker_torque/sitecustomize.py) in the
`hsb` subprocesses that tests start. Every other bound stays. Tests of the scan itself ask for the
`product_support_bounds` fixture. The gate switches itself off once the robot is within the bound;
delete this file's gate and tests/_until_walker_torque/ then.
"""

from __future__ import annotations

import os
from pathlib import Path

import mujoco
import numpy as np
import pytest

from robots import scan

PRODUCT_JOINT_DAMPING_BOUND = scan.MAX_JOINT_DAMPING_NMS_PER_RAD


def _robot_max_passive_damping() -> float:
    import robots

    m = robots.get("hsb_humanoid").build_spec().compile()
    hinge = m.jnt_type[m.dof_jntid] == int(mujoco.mjtJoint.mjJNT_HINGE)
    return float(np.max(m.dof_damping[hinge]))


_LEGACY_DAMPING = _robot_max_passive_damping()
UNTIL_WALKER_TORQUE = _LEGACY_DAMPING > PRODUCT_JOINT_DAMPING_BOUND

if UNTIL_WALKER_TORQUE:
    scan.MAX_JOINT_DAMPING_NMS_PER_RAD = _LEGACY_DAMPING
    os.environ["HSB_TEST_JOINT_DAMPING_BOUND"] = repr(_LEGACY_DAMPING)
    _gate = str(Path(__file__).parent / "_until_walker_torque")
    os.environ["PYTHONPATH"] = os.pathsep.join(p for p in (_gate, os.environ.get("PYTHONPATH")) if p)


@pytest.fixture
def product_support_bounds(monkeypatch):
    """The support scan with the bounds the product uses."""
    monkeypatch.setattr(scan, "MAX_JOINT_DAMPING_NMS_PER_RAD", PRODUCT_JOINT_DAMPING_BOUND)
