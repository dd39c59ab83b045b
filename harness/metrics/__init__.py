"""Scoring maths: pure functions, arrays in, numbers out; no I/O, no printing.

  so3.py          numpy-only rotations (quaternion <-> matrix, angle), fast to import
  association.py  associate(t_ref, t_est, max_diff_s, offset_s): evo's nearest-time matching
  alignment.py    fit(method, ...) -> Similarity: se3 | sim3 | origin | posyaw | none (Umeyama)
  trajectory.py   ATE, RPE (evo's pairing in frames / metres, all pairs), drift, KITTI segments, stats
  evaluate.py     evaluate(ref, est, EvalOptions) -> EvalResult: the whole of `hsb eval`
  episode.py      score_slam(...) -> slam.* of metrics.json (and re-exports the two below)
  navigation.py   score_navigation(...) -> nav.* (Habitat Success, SPL, SoftSPL)
  compute.py      score_compute(...) -> compute.*; percentile, cpu_seconds, peak_rss_mb
  synthetic.py    generated walking-camera trajectories and perturbed estimates (tests, benchmarks)
  errors.py       ScoringError and its kinds (AssociationError, AlignmentError, PairingError)
"""
