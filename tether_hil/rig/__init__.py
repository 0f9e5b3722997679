"""The rig on ROS 2: ``tether-hil run`` (:mod:`.run`) and its process supervisor
(:mod:`.supervisor`), the ROS environment of a run (:mod:`.ros_env`), the recorder node
(:mod:`.recorder`, :mod:`.recorder_config`, :mod:`.merged_subscriptions`), in-process
recording (:mod:`.inprocess`, :mod:`.inprocess_queue`) and the view node
(:mod:`.view_node`). The only part of ``tether_hil`` that imports rclpy."""
from tether_hil.rig.run import RunOutcome, execute, node_parameters, report
from tether_hil.rig.supervisor import Supervisor

__all__ = ['RunOutcome', 'Supervisor', 'execute', 'node_parameters', 'report']
