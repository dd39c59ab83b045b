name: full
description: >
  The paper suite: every scene family x 20 seeds x every built-in SLAM system on the default tour, plus
  people walking and the human gait with head sweeps. Hours on two cores; meant for a Ray cluster.
defaults:
  duration_s: 600.0
matrix:
  - scenes: [apartment, corridor, office, warehouse]
    seeds: {first: 0, count: 20}
    slam: [oracle, rgbd_vo]
    nav: [tour]
  - scenes: [apartment, office]
    seeds: {first: 100, count: 10}
    slam: [rgbd_vo]
    nav: [tour]
    overrides: {dynamic: 3}
  - scenes: [apartment, office]
    seeds: {first: 200, count: 10}
    slam: [rgbd_vo]
    nav: [tour]
    overrides: {gait: human, look_around_dps: 45.0}
