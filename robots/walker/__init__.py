"""The walking controller of the hsb humanoid (see controller.py for the loop of one tick)."""

from robots.walker.controller import (CONTROL_RATE_HZ, GAITS, VX_RANGE_MPS, VY_RANGE_MPS, YAW_RATE_RANGE_RAD_S,
                                      GaitProfile, Walker)

__all__ = ["Walker", "GAITS", "GaitProfile", "CONTROL_RATE_HZ", "VX_RANGE_MPS", "VY_RANGE_MPS",
           "YAW_RATE_RANGE_RAD_S"]
