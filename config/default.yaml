# tether_hil default case: 300 km circular orbit, 20 km tether, 500 kg subsatellite,
# 10 deg initial out-of-plane offset, centre-manifold law (Ji & Gao 1993).
# One file serves every node: shared physics under /**, node values under /**/NODE (any namespace).
# Units are SI (m, s, kg, N, rad). Integers are accepted where floats are meant.
/**:
  ros__parameters:
    orbit_radius: 6678137.0            # r0 [m]: 6378.137 km + 300 km
    gravitational_parameter: 3.986004418e14  # mu [m^3/s^2]
    subsatellite_mass: 500.0           # m [kg]
    nominal_length: 20000.0            # l* [m]
    equilibrium: outward               # x0: theta = 0, subsatellite above the main satellite
    tension_min: 5.0                   # smallest -T [N]
    tension_max: 100.0                 # largest -T [N]
    control_period: 5.0                # [s] of simulation time per state/command
    mode: lockstep                     # or realtime; the rig's clock: shared by every node

/**/tether_plant:
  ros__parameters:
    # phi, omega_phi, theta, omega_theta, length, length_rate (added to the equilibrium)
    initial_offset: [0.17453292519943295, 0.0, 0.0, 0.0, 0.0, 0.0]   # phi = 10 deg

/**/tether_controller:
  ros__parameters:
    law: centre_manifold
    closed_loop_poles: [-1.0, -1.5, -2.0, -2.5]   # A^- poles [Omega]
    m_bar: 0.0
    p_bar: 0.0
    decay_per_orbit: 40.0              # target slope of 1/A^2 [rad^-2 per orbit]
