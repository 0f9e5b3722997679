# tether-hil campaign: Monte Carlo dispersions around the default case (config/default.yaml).
# Values in SI units, as in the params file (rad, rad/s, m, m/s, kg, s, N/s).
# normal: mean (default: the base value) and std, or relative (std = relative x |base|);
# uniform: low, high; truncated_normal: normal's keys and low, high.
params_file: ../default.yaml           # the base case, relative to this file
laws: [centre_manifold, scheduled]     # every sample runs under every law
seed: 1
samples: 200
horizon_orbits: 10
target:
  amplitude_deg: 3.0                   # converged: A falls below it and stays there
  theta_max_deg: 20.0                  # and max |theta~| over the run stays below it
  length_max: 0.3                      # and max |l - l*| stays below 30 % of l*
dispersions:
  subsatellite_mass:       {distribution: normal, relative: 0.05}            # 500 kg +- 5 %
  nominal_length:          {distribution: truncated_normal, relative: 0.02,
                            low: 19000.0, high: 21000.0}
  orbit_radius:            {distribution: uniform, low: 6628137.0, high: 6728137.0}  # 250..350 km
  initial_offset.phi:      {distribution: uniform, low: 0.0873, high: 0.349}  # 5..20 deg
  initial_offset.theta:    {distribution: normal, mean: 0.0, std: 0.035}      # 2 deg
  initial_offset.length:   {distribution: normal, mean: 0.0, std: 200.0}
  sensor_bias.phi:         {distribution: normal, mean: 0.0, std: 0.002}
  sensor_noise_std.phi:    {distribution: uniform, low: 0.0, high: 0.005}
  sensor_noise_std.length: {distribution: uniform, low: 0.0, high: 5.0}
  command_delay_periods:   {distribution: uniform, low: 0, high: 2}
  command_drop_probability: {distribution: uniform, low: 0.0, high: 0.1}
  actuator_time_constant:  {distribution: truncated_normal, mean: 10.0, std: 10.0,
                            low: 0.0, high: 60.0}
