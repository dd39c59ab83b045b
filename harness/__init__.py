"""humanoid-slam-bench harness. Kept import-free so `hsb eval` and SLAM code start fast."""

__version__ = "0.1.0"
