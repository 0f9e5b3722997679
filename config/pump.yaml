# tether_hil default case: 300 km circular orbit, 20 km tether, 500 kg subsatellite,
# 10 deg initial out-of-plane offset; law pump: the tension pumps energy out of phi at
# twice the libration frequency (tether_controller/law/pump.py, README "Law pump").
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
    law: pump
    closed_loop_poles: [-2.09, -0.96, -0.91, -0.77]   # A^- poles while pumping [Omega] (its default)
    pump_gain: 2.91                    # tension wave amplitude, in nominal tensions [-]
    pump_phase: -2.8623399732707004    # delta [rad]: 196 deg, behind cos 2s
    pump_on_amplitude: 0.01832595714594046    # A_on [rad]: 1.05 deg, full pumping above
    pump_off_amplitude: 0.015009831567151233  # A_off [rad]: 0.86 deg, linear law below
    pump_settle_poles: [-3.61, -3.22, -2.81, -2.15]   # settling A^- poles [Omega]
