name: smoke
description: >
  Every scene family once with the oracle, and the RGB-D VO baseline on two families: short tours,
  under 3 minutes on two cores. A quick check that nothing is broken end to end.
defaults:
  tour_length_m: 8.0
  duration_s: 60.0
matrix:
  - scenes: [apartment, corridor, office, warehouse]
    seeds: [0]
    slam: [oracle]
    nav: [tour]
  - scenes: [apartment, office]
    seeds: [0]
    slam: [rgbd_vo]
    nav: [tour]
