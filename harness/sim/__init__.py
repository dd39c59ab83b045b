"""Simulation of the head sensor rig: mounting (rig), offscreen rendering (render), sensor models and
the SensorSuite the episode loop drives (sensors), and a small test world (demo_scene).

Import the submodules directly; this package imports nothing so that light commands stay fast."""

# Bump on any change that alters what the sensors deliver for the same state and seed (rendering,
# noise models, their random draws). Recorded as versions.sensors in metrics.json.
# 0.2.0: noise pools, fixed-count depth dropouts, float32 depth grid, nearest-mip texture minification.
# 0.3.0: calibration error and camera-IMU time offset on by default (factory-calibrated head); the
#        right camera's nominal extrinsic is the left's times a stereo error (another calibration draw);
#        motion blur as a line kernel as long as the head's measured motion across the exposure;
#        auto-exposure with lag and vignetting (harness/sensor_models/exposure.py), on by default.
SENSORS_VERSION = "0.3.0"
