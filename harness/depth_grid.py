"""The depth sensor's 1 mm grid, in one place: what the live sensor measures, what the sensor log stores
as uint16 PNGs and what replay reads back are the same float32 values bit for bit. numpy and OpenCV
only, so reading a log needs no MuJoCo."""

from __future__ import annotations

import cv2
import numpy as np

def depth_to_mm_u16(z_m: np.ndarray) -> np.ndarray:
    """Planar depth (m) -> uint16 whole millimetres (round half to even); 0 (no return) where z <= 0,
    z is NaN or beyond the uint16 range (65.535 m)."""
    mm = np.multiply(np.asarray(z_m, dtype=np.float32), np.float32(1000.0))
    np.rint(mm, out=mm)
    mm[~((mm > 0) & (mm <= 65535))] = 0.0
    return mm.astype(np.uint16)


def depth_from_mm(mm_u16: np.ndarray) -> np.ndarray:
    """uint16 millimetres -> float32 metres on the grid: mm / 1000 in float32, which equals the float64
    quotient rounded to float32 for every uint16 value (tests/test_sensors_record.py checks all 65536)."""
    return np.asarray(mm_u16, dtype=np.uint16).astype(np.float32) / np.float32(1000.0)


def depth_on_mm_grid(z_m: np.ndarray) -> np.ndarray:
    """Planar depth (m) rounded to whole millimetres, float32; 0 = no return (see depth_to_mm_u16).
    Equal bit for bit to depth_from_mm(depth_to_mm_u16(z_m)): whole numbers up to 65535 survive the
    uint16 round trip exactly, so it is skipped (two passes over the image fewer, per frame)."""
    mm = np.multiply(np.asarray(z_m, dtype=np.float32), np.float32(1000.0))
    np.rint(mm, out=mm)
    # whole numbers now: 0 < mm <= 65535 is 1 <= mm <= 65535 (NaN and inf fall outside); OpenCV's
    # range mask is one pass where numpy's compare-and-assign took four
    mm = cv2.bitwise_and(mm, mm, mask=cv2.inRange(mm, 1.0, 65535.0))
    mm /= np.float32(1000.0)
    return mm
