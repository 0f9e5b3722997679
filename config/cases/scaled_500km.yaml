# tether_hil case "scaled_500km": 500 km circular orbit, 8 km tether, 150 kg
# subsatellite, 10 deg initial out-of-plane offset, band 0.5502..11.0034 N: the default
# case's band relative to the nominal tension T* = -m u (4.405 N here, 40.031 N there:
# 5..100 N = 0.1249..2.4981 T*). Law pump's parameters are normalised by T* and
# the orbit rate, so this checks that they generalise to another altitude, length and
# mass with the same relative band (issue 14; docs/optimal.md, README "Law pump").
# One file serves every node: shared physics under /**, node values under the node name.
# Units are SI (m, s, kg, N, rad). Integers are accepted where floats are meant.
/**:
  ros__parameters:
    orbit_radius: 6878137.0            # r0 [m]: 6378.137 km + 500 km
    gravitational_parameter: 3.986004418e14  # mu [m^3/s^2]
    subsatellite_mass: 150.0           # m [kg]
    nominal_length: 8000.0             # l* [m]
    equilibrium: outward               # x0: theta = 0, subsatellite above the main satellite
    tension_min: 0.5502                # smallest -T [N]
    tension_max: 11.0034               # largest -T [N]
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
