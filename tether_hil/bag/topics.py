"""Rig topics in rosbag2's vocabulary: the recorded QoS and the bag's topic records."""
from __future__ import annotations

from tether_hil.bag import (RUN_RECORD_DEFINITION, RUN_RECORD_TYPE, QosProfile, TopicSpec,
                            qos_yaml)
from tether_rig import messages


def bag_qos(qos):
    """A ROS QoS profile in rosbag2's vocabulary (a :class:`tether_hil.bag.QosProfile`)."""
    def policy(value) -> str:
        return value.name.lower()

    return QosProfile(
        reliability=policy(qos.reliability), durability=policy(qos.durability),
        history=policy(qos.history), depth=int(qos.depth),
        deadline_ns=qos.deadline.nanoseconds, lifespan_ns=qos.lifespan.nanoseconds,
        liveliness=policy(qos.liveliness),
        liveliness_lease_duration_ns=qos.liveliness_lease_duration.nanoseconds,
        avoid_ros_namespace_conventions=bool(qos.avoid_ros_namespace_conventions))


def schema_definition(msg_type) -> str:
    """The schema text a bag gives ``msg_type``: its message definition, but for the run
    record's type (``std_msgs/msg/String``, of ``tether/parameter_changes`` too), whose
    schema every bag holds already: a bag has one schema per type."""
    if messages.type_name(msg_type) == RUN_RECORD_TYPE:
        return RUN_RECORD_DEFINITION
    return messages.message_definition(msg_type)


def bag_topic(topic: str, qos):
    """The :class:`tether_hil.bag.TopicSpec` of one rig topic offered with ``qos``."""
    msg_type = messages.message_type(topic)
    return TopicSpec(name='/' + topic.lstrip('/'), type_name=messages.type_name(msg_type),
                     definition=schema_definition(msg_type), qos_yaml=qos_yaml([bag_qos(qos)]))
