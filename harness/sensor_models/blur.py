"""Rotational motion blur sized by the head's measured angular rate and the exposure (numpy + OpenCV).

While the shutter is open the camera turns by omega * s (s in [-E/2, E/2] about mid-exposure, the
frame's pose). A ray on the optical axis then moves in the image at

    v = (-fx * omega_y, fy * omega_x)   px/s   (omega in the optical frame: x right, y down, z forward)

so the frame is the render convolved with a line: a box PSF of length |v| * E pixels along v, centred
(the mean of the render shifted by v * s over the exposure). A still head gives a zero-length line:
no blur and no cost. One kernel serves the whole image; what it leaves out, measured against real
sub-frame renders in tests/test_sensors_noise.py: rotation about the optical axis (head roll; the walk's
head motion is yaw and pitch) and the faster image motion off-axis (x(1 + (x/f)^2) for yaw: 1.6x at the
edge of a 60 deg view). Cost: one filter2D pass while the line is at most MAX_LINE_PX long (direct
convolution; OpenCV switches to a DFT beyond 11x11 kernels, 10x slower), a longer line is cut into
equal pieces, one filtered piece shifted and summed.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

MIN_BLUR_PX = 0.1  # shorter motion than this changes no 8-bit pixel value measurably: no blur
MAX_LINE_PX = 9.0  # longest line drawn in one kernel (kernel side <= 11: OpenCV's direct path)


def image_motion_px(omega_cam: np.ndarray, fx: float, fy: float, exposure_s: float) -> np.ndarray:
    """Image motion (px, (dx, dy)) of the principal point across the exposure for an angular rate
    omega_cam (rad/s, optical frame); its length is the blur length."""
    w = np.asarray(omega_cam, dtype=np.float64).reshape(3)
    return np.array([-fx * w[1], fy * w[0]]) * float(exposure_s)


def line_kernel(motion_px: np.ndarray) -> np.ndarray | None:
    """The box PSF of a centred line of motion_px (dx, dy) pixels as an odd square float32 kernel that
    sums to 1 (the line sampled every <= 0.25 px, each sample spread bilinearly over its 4 pixels);
    None below MIN_BLUR_PX."""
    dx, dy = (float(v) for v in np.asarray(motion_px, dtype=np.float64).reshape(2))
    length = math.hypot(dx, dy)
    if length < MIN_BLUR_PX:
        return None
    half = int(math.ceil(length / 2.0)) + 1  # +1: room for the bilinear spread of the end samples
    side = 2 * half + 1
    n = max(2, int(math.ceil(4.0 * length)) + 1)
    s = np.linspace(-0.5, 0.5, n)
    x, y = half + s * dx, half + s * dy
    x0, y0 = np.floor(x).astype(int), np.floor(y).astype(int)
    fx, fy = x - x0, y - y0
    k = np.zeros((side, side), dtype=np.float64)
    for ox, oy, w in ((0, 0, (1 - fx) * (1 - fy)), (1, 0, fx * (1 - fy)), (0, 1, (1 - fx) * fy), (1, 1, fx * fy)):
        np.add.at(k, (y0 + oy, x0 + ox), w)
    # trim empty border rows/columns symmetrically so the kernel stays centred
    while side > 3 and not k[0].any() and not k[-1].any() and not k[:, 0].any() and not k[:, -1].any():
        k = k[1:-1, 1:-1]
        side -= 2
    return (k / k.sum()).astype(np.float32)


def motion_blur(img: np.ndarray, motion_px: np.ndarray, dst: np.ndarray | None = None) -> np.ndarray | None:
    """img (HxW or HxWx3 uint8) convolved with the centred line of motion_px (dx, dy) px, as float32
    (unrounded, for the noise step to round once); None when the motion is below MIN_BLUR_PX (the
    caller keeps the image). Borders replicate. dst: a float32 array of img's shape to write into
    (reused frame after frame, it saves the page faults of a fresh multi-MB array)."""
    motion = np.asarray(motion_px, dtype=np.float64).reshape(2)
    length = float(np.hypot(*motion))
    if length < MIN_BLUR_PX:
        return None
    pieces = max(1, int(math.ceil(length / MAX_LINE_PX)))
    piece = motion / pieces
    out = cv2.filter2D(img, cv2.CV_32F, line_kernel(piece), dst=dst, borderType=cv2.BORDER_REPLICATE)
    if pieces == 1:
        return out
    # the line = a piece convolved with `pieces` points spaced one piece apart, centred
    h, w = img.shape[:2]
    acc = np.zeros_like(out)
    for j in range(pieces):
        t = piece * (j - (pieces - 1) / 2.0)
        shift = np.array([[1.0, 0.0, t[0]], [0.0, 1.0, t[1]]])
        cv2.accumulate(cv2.warpAffine(out, shift, (w, h), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE), acc)
    acc *= np.float32(1.0 / pieces)
    return acc
