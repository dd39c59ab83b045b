"""Test-only: tests/conftest.py puts this folder on PYTHONPATH of the subprocesses tests start, until the
walker-torque change lands. When robots.scan is imported, its passive-damping bound is raised to
HSB_TEST_JOINT_DAMPING_BOUND (today's robot's 60 Nms/rad); nothing else changes, nothing is imported early."""

import importlib.abc
import importlib.machinery
import os
import sys


class _RaiseDampingBound(importlib.abc.MetaPathFinder):
    def find_spec(self, fullname, path, target=None):
        if fullname != "robots.scan":
            return None
        sys.meta_path.remove(self)
        spec = importlib.machinery.PathFinder.find_spec(fullname, path)
        run = spec.loader.exec_module

        def exec_module(module):
            run(module)
            module.MAX_JOINT_DAMPING_NMS_PER_RAD = float(os.environ["HSB_TEST_JOINT_DAMPING_BOUND"])

        spec.loader.exec_module = exec_module
        return spec


if os.environ.get("HSB_TEST_JOINT_DAMPING_BOUND"):
    sys.meta_path.insert(0, _RaiseDampingBound())
