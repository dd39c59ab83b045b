"""Sensor noise models apart from MuJoCo (numpy / OpenCV only): imu (white noise, bias walk), camera
(blur, exposure and vignetting, read noise, depth grid, depth noise, range, dropouts; the noise pool),
blur (the motion-blur line kernel), exposure (auto-exposure and vignetting). The MuJoCo-side sensor
suite (harness/sim/sensors.py) and the sensor-log reader (harness/record.py) both use them.
Import the submodules directly."""
