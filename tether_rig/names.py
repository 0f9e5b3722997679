"""Names of the rig's contract: the state order, the nodes and the params-file sections."""
from __future__ import annotations

# The state order, used everywhere: arrays, messages, bags, parameters.
STATE_NAMES = ('phi', 'omega_phi', 'theta', 'omega_theta', 'length', 'length_rate')
PHI, OMEGA_PHI, THETA, OMEGA_THETA, LENGTH, LENGTH_RATE = range(6)

PLANT_NODE = 'tether_plant'
CONTROLLER_NODE = 'tether_controller'
RECORDER_NODE = 'tether_recorder'
VIEW_NODE = 'tether_view'
NODE_NAMES = (PLANT_NODE, CONTROLLER_NODE, RECORDER_NODE, VIEW_NODE)
RIG_STATUS_NODES = (PLANT_NODE, CONTROLLER_NODE)  # publish sealed /diagnostics statuses

SHARED_SECTION = '/**'  # params-file section that every node reads
MODES = ('lockstep', 'realtime')  # parameter mode: the rig's clock
ROS_PARAMETERS = 'ros__parameters'
# The stamp a realtime tether/state_true names for a step under the nominal tension (no
# command held); written as frame_id "none" (tether_rig.messages.command_stamp).
NO_COMMAND = -1
MAX_SIM_TIME = 9.2e9  # [s]: 2^63 ns, the range of the int64 stamps of simulation time
