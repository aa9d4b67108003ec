# The default sweep: docs/ROBUSTNESS.md is generated from it (scripts/sweep, README "Sweeps").
# Add a scenario of config/scenarios/ by adding its name to a scenario list: one line.
description: >-
  CC and MPC on every suite scenario at 30 and 50 km/h, mu 0.85 and 0.5, on the nominal plant and on
  the plant mismatched against the controllers' model (mass +20 %, yaw inertia +20 %, cornering
  stiffness factor 16 -> 12); the low-speed hairpin and junction also at the speed they define, in
  front and in four-wheel steering; the mu 0.3 variants at their own speed.
matrix:
  - scenario: [park, short, lane_change, obstacle_avoidance, slalom, circle, junction, hairpin, random_park,
               random_park_seed7]
    controller: [cc, mpc]
    speed_kmh: [30.0, 50.0]
    mu: [0.85, 0.5]
    plant: [nominal, mismatch]
  - scenario: [hairpin, junction]
    controller: [cc, mpc]
    speed_kmh: [null]
    mu: [0.85, 0.5]
    steering_mode: [front, four_wheel]
  - scenario: [park_mu03, lane_change_mu03]
    controller: [cc, mpc]
    speed_kmh: [null]
plants:
  mismatch:
    vehicle.mass_kg: "+20%"
    vehicle.yaw_inertia_kgm2: "+20%"
    tyre.cornering_stiffness_factor: 12.0
# A lockstep case of the suite takes well under a minute of wall time (a step the tracker refuses
# is answered by the chassis' stop, so a refusal ends as timeout in sim time); a graph that hangs
# ends here.
wall_timeout_s: 180.0
keep_bags: 6
