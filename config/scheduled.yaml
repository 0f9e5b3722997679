# tether_hil scheduled law on the default case: 300 km circular orbit, 20 km tether, 500 kg
# subsatellite, 10 deg initial out-of-plane offset; law scheduled: the centre-manifold law
# with n_bar scheduled on the out-of-plane amplitude so that its quadratic tension swing
# uses 80 % of the band on each side of the nominal tension (docs/beyond_the_paper.md).
# One file serves every node: shared physics under /**, node values under the node name.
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
    law: scheduled
    closed_loop_poles: [-1.0, -1.5, -2.0, -2.5]   # A^- poles [Omega]
    m_bar: 0.0
    p_bar: 0.0
    schedule_fraction: 0.8             # share of the band the quadratic swing m |u~| may use
    n_bar_max: 1.0e8                   # largest |n_bar| [s^2/rad]: reached below ~0.75 deg
