"""The simulation's physical constants, defined once (import-free: replay and `hsb eval` import them too)."""

PHYSICS_RATE_HZ = 600.0  # MuJoCo steps per second (FACTS.md: the walker's gains are tuned at this rate)
GRAVITY_MPS2 = 9.81  # MuJoCo's default |gravity|, which every scene keeps (robots/scan.py checks it)
