name: tiny
description: >
  Four very short oracle episodes (a 3 m tour, at most 12 s of sim time each): seconds on two cores.
  For the tests of the suite machinery, not for judging a SLAM system.
defaults:
  tour_length_m: 3.0
  duration_s: 12.0
matrix:
  - scenes: [corridor, apartment]
    seeds: [1, 2]
    slam: [oracle]
    nav: [tour]
