"""The closed loop offline, without ROS: the scalar loop (:mod:`.loop`) the nodes' code runs
in, what a trajectory shows (:mod:`.metrics`), many trajectories at once (:mod:`.batch`),
the engine that spreads them over Dask workers (:mod:`.engine`) and the generated cases
(:mod:`.cases`)."""
from tether_hil.offline.batch import Batch, run_batch
from tether_hil.offline.engine import Engine, EngineSettings
from tether_hil.offline.loop import simulate, steps_for_orbits
from tether_hil.offline.metrics import amplitude, fitted_decay_per_orbit, orbits_to, summarize
from tether_hil.offline.trajectory import Trajectory

__all__ = ['Batch', 'Engine', 'EngineSettings', 'Trajectory', 'amplitude',
           'fitted_decay_per_orbit', 'orbits_to', 'run_batch', 'simulate', 'steps_for_orbits',
           'summarize']
