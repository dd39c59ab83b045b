# Tolerances for `hsb compare` (harness/suite/compare.py). Per metric: which direction is worse, and how
# much worse the paired mean difference may be before it counts: rel * |baseline mean| + abs (the
# metric's own unit). A regression needs the whole 95 % bootstrap interval of the paired difference
# beyond that; timings (compute.*) are not judged: they drift up to 2x with the host's load.
bootstrap_resamples: 2000
bootstrap_seed: 0
metrics:
  suite.success:            {worse: lower,  rel: 0.0,  abs: 0.0}    # success may not drop
  slam.ate_rmse_m:          {worse: higher, rel: 0.10, abs: 0.01}   # 10 % + 1 cm
  slam.ate_online_rmse_m:   {worse: higher, rel: 0.10, abs: 0.02}
  slam.ate_rot_rotalign_rmse_deg: {worse: higher, rel: 0.10, abs: 0.2}
  slam.rpe_trans_rmse_m:    {worse: higher, rel: 0.10, abs: 0.005}
  slam.rpe_rot_rmse_deg:    {worse: higher, rel: 0.10, abs: 0.1}
  slam.drift_pct:           {worse: higher, rel: 0.10, abs: 0.5}
  slam.tracking_lost_frac:  {worse: higher, rel: 0.0,  abs: 0.02}
  slam.bad_frames_frac:     {worse: higher, rel: 0.0,  abs: 0.02}
  slam.coverage:            {worse: lower,  rel: 0.0,  abs: 0.0}
  nav.success:              {worse: lower,  rel: 0.0,  abs: 0.0}
  nav.spl:                  {worse: lower,  rel: 0.0,  abs: 0.02}
  robot.falls:              {worse: higher, rel: 0.0,  abs: 0.0}
  robot.collisions:         {worse: higher, rel: 0.0,  abs: 0.5}
