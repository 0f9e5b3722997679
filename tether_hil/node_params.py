"""The parameter tables of tether_hil's nodes (recorder, view) and the registry of every
node's table (README "Parameters")."""
from __future__ import annotations

from tether_controller.params import CONTROLLER_PARAMS
from tether_rig.names import CONTROLLER_NODE, PLANT_NODE, RECORDER_NODE, VIEW_NODE
from tether_rig.params import SHARED_PARAMS, ParamSpec
from tether_sim.params import PLANT_PARAMS

RECORDER_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec('bag_path', 'str', '',
              'directory of the bag to write (required); it must not exist or be empty '
              'unless overwrite is true'),
    ParamSpec('overwrite', 'bool', False,
              'replace an existing bag at bag_path (only a directory holding a bag\'s files)'),
)

VIEW_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec('view_rate', 'float', 10.0,
              'tether/markers and tether/view_signals per second of wall time [Hz], in '
              '(0, 100]: the latest true state, never every step'),
    ParamSpec('trail_points', 'int', 200,
              'subsatellite positions in the fading trail, in [0, 100000] (0: none)'),
    ParamSpec('show_axes', 'bool', True,
              'draw the local vertical, along-track and orbit-normal axes'),
    ParamSpec('foxglove_port', 'int', 0,
              'port of a Foxglove WebSocket server streaming the view and the rig\'s '
              'topics, in [0, 65535]; 0: no server'),
    ParamSpec('foxglove_host', 'str', '127.0.0.1',
              'address the Foxglove server listens on (default: this machine only)'),
)

# What each node declares, shared section first.
NODE_SPECS: dict[str, tuple[ParamSpec, ...]] = {
    PLANT_NODE: SHARED_PARAMS + PLANT_PARAMS,
    CONTROLLER_NODE: SHARED_PARAMS + CONTROLLER_PARAMS,
    RECORDER_NODE: SHARED_PARAMS + RECORDER_PARAMS,
    VIEW_NODE: SHARED_PARAMS + VIEW_PARAMS,
}

__all__ = ['RECORDER_PARAMS', 'VIEW_PARAMS', 'NODE_SPECS']
