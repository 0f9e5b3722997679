"""tether_sim: the tethered-satellite plant (pure model, integrator) and its ROS node."""
