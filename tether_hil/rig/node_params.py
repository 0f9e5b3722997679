"""What each node of the rig declares: the registry of every node's parameter table, each
package's own table beside the shared one (README "Parameters")."""
from __future__ import annotations

from tether_controller.params import CONTROLLER_PARAMS
from tether_hil.present.view import VIEW_PARAMS
from tether_hil.rig.recorder_config import RECORDER_PARAMS
from tether_rig.names import CONTROLLER_NODE, PLANT_NODE, RECORDER_NODE, VIEW_NODE
from tether_rig.params import SHARED_PARAMS, ParamSpec
from tether_sim.params import PLANT_PARAMS

# What each node declares, shared section first.
NODE_SPECS: dict[str, tuple[ParamSpec, ...]] = {
    PLANT_NODE: SHARED_PARAMS + PLANT_PARAMS,
    CONTROLLER_NODE: SHARED_PARAMS + CONTROLLER_PARAMS,
    RECORDER_NODE: SHARED_PARAMS + RECORDER_PARAMS,
    VIEW_NODE: SHARED_PARAMS + VIEW_PARAMS,
}
