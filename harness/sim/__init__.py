"""Simulation of the head sensor rig: mounting (rig), offscreen rendering (render), sensor models and
the SensorSuite the episode loop drives (sensors), and a small test world (demo_scene).

Import the submodules directly; this package imports nothing so that light commands stay fast."""
