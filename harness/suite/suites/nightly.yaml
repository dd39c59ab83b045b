name: nightly
description: >
  Every scene family x 5 seeds x {oracle, rgbd_vo} on the default 60 m tour (40 episodes): the nightly
  regression suite, meant to finish well under 60 minutes on two cores.
defaults:
  duration_s: 300.0
matrix:
  - scenes: [apartment, corridor, office, warehouse]
    seeds: {first: 0, count: 5}
    slam: [oracle, rgbd_vo]
    nav: [tour]
