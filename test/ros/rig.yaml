# The rig the ROS tests start from (tests override single values in a copy).
# Default physics: 300 km orbit, 20 km tether, 500 kg; phi starts 10 deg off.
/**:
  ros__parameters:
    orbit_radius: 6678137.0
    gravitational_parameter: 3.986004418e+14
    subsatellite_mass: 500.0
    nominal_length: 20000.0
    equilibrium: outward
    tension_min: 5.0
    tension_max: 100.0
    control_period: 5.0
    mode: lockstep

/**/tether_plant:
  ros__parameters:
    initial_offset: [0.17453292519943295, 0.0, 0.0, 0.0, 0.0, 0.0]

/**/tether_controller:
  ros__parameters:
    law: centre_manifold
    closed_loop_poles: [-1.0, -1.5, -2.0, -2.5]
    decay_per_orbit: 40.0
