# tether_hil case "high_orbit": 600 km circular orbit, 12 km tether, 250 kg subsatellite,
# 8 deg initial out-of-plane offset, band 0..200 N (the figures of issue 14).
# One file serves every node: shared physics under /**, node values under the node name.
# Units are SI (m, s, kg, N, rad). Integers are accepted where floats are meant.
/**:
  ros__parameters:
    orbit_radius: 6978137.0            # r0 [m]: 6378.137 km + 600 km
    gravitational_parameter: 3.986004418e14  # mu [m^3/s^2]
    subsatellite_mass: 250.0           # m [kg]
    nominal_length: 12000.0            # l* [m]
    equilibrium: outward               # x0: theta = 0, subsatellite above the main satellite
    tension_min: 0.0                   # smallest -T [N]
    tension_max: 200.0                 # largest -T [N]
    control_period: 5.0                # [s] of simulation time per state/command
    mode: lockstep                     # or realtime; the rig's clock: shared by every node

/**/tether_plant:
  ros__parameters:
    # phi, omega_phi, theta, omega_theta, length, length_rate (added to the equilibrium)
    initial_offset: [0.13962634015954636, 0.0, 0.0, 0.0, 0.0, 0.0]   # phi = 8 deg

/**/tether_controller:
  ros__parameters:
    law: centre_manifold
    closed_loop_poles: [-1.0, -1.5, -2.0, -2.5]   # A^- poles [Omega]
    m_bar: 0.0
    p_bar: 0.0
    decay_per_orbit: 40.0              # target slope of 1/A^2 [rad^-2 per orbit]
