# tether_hil default case: 300 km circular orbit, 20 km tether, 500 kg subsatellite,
# 10 deg initial out-of-plane offset; law mpc: the time-optimal problem re-solved over a
# shrinking horizon from the measured state (tether_controller/law/mpc.py, README "Law mpc").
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
    lockstep_timeout: 900.0            # [s] of wall time: the first answer waits for the search
    # phi, omega_phi, theta, omega_theta, length, length_rate (added to the equilibrium)
    initial_offset: [0.17453292519943295, 0.0, 0.0, 0.0, 0.0, 0.0]   # phi = 10 deg

/**/tether_controller:
  ros__parameters:
    law: mpc
    mpc_replan_periods: 20             # re-solve every 20 control periods (100 s)
    mpc_target_deg: 0.97               # the plan's out-of-plane amplitude [deg], inside the 1 deg box
    mpc_box_fraction: 0.5              # the plan ends in half the in-plane terminal box
    mpc_max_orbits: 3.0                # the first search's longest horizon [orbits]
    mpc_max_iter: 100                  # IPOPT iterations per re-solve
    closed_loop_poles: [-3.61, -3.22, -2.81, -2.15]   # station keeping after the plan [Omega]
