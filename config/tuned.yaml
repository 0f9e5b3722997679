# tether_hil params tuned by: tether-hil tune --params-file config/default.yaml --max-offset-deg 10 -o config/tuned.yaml
# from config/default.yaml: the fastest centre-manifold law found whose runs from phi up to 10 deg
# (alone and with theta 2 deg, l +1 %) keep the tension in its band and decay
# within 10% of the prediction (3-orbit runs, fit from orbit 1). Predicted decay 100.5 rad^-2/orbit,
# 2.51 x the starting 40.
/**:
  ros__parameters:
    orbit_radius: 6678137.0
    gravitational_parameter: 398600441800000.0
    subsatellite_mass: 500.0
    nominal_length: 20000.0
    equilibrium: outward
    tension_min: 5.0
    tension_max: 100.0
    control_period: 5.0
    mode: lockstep                     # or realtime; the rig's clock: shared by every node
/**/tether_plant:
  ros__parameters:
    initial_offset: [0.17453292519943295, 0.0, 0.0, 0.0, 0.0, 0.0]
/**/tether_controller:
  ros__parameters:
    law: centre_manifold
    closed_loop_poles: [-1.5, -2.25, -3.0, -3.75]
    m_bar: 0.0
    p_bar: 21397846094.297104
    decay_per_orbit: 100.49427472635699
