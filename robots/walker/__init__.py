"""The walking controller of the hsb humanoid (see controller.py for the loop of one tick)."""

from robots.walker.command_range import COMMAND_RANGES, CommandRange
from robots.walker.controller import CONTROL_RATE_HZ, GAITS, GaitProfile, Walker

__all__ = ["Walker", "GAITS", "GaitProfile", "CONTROL_RATE_HZ", "COMMAND_RANGES", "CommandRange"]
