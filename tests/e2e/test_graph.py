"""The node as rclpy sees it in the ROS graph: names and types."""
from rclpy.action import get_action_server_names_and_types_by_node

from conftest import wait_until

NODE = "tray_transport_node"


def _by_node(ros, fn):
    def probe():
        try:
            return dict(fn(NODE, "/"))
        except Exception:
            return {}
    return probe


def test_node_name(ros, tray_node):
    found = wait_until(lambda: (NODE, "/") in ros.node.get_node_names_and_namespaces(), 30, f"node {NODE}")
    assert found


def test_service(ros, tray_node):
    services = wait_until(lambda: dict(ros.node.get_service_names_and_types()).get("/plan_transport"), 30,
                          "/plan_transport service")
    assert services == ["tray_transport/srv/PlanTransport"]
    by_node = wait_until(_by_node(ros, ros.node.get_service_names_and_types_by_node), 30, "services by node")
    assert by_node.get("/plan_transport") == ["tray_transport/srv/PlanTransport"]


def test_action(ros, tray_node):
    def probe():
        try:
            return dict(get_action_server_names_and_types_by_node(ros.node, NODE, "/"))
        except Exception:
            return {}
    actions = wait_until(lambda: probe().get("/plan_transport"), 30, "/plan_transport action server")
    assert actions == ["tray_transport/action/PlanTransport"]


def test_topics(ros, tray_node):
    want = {
        "/tray_trajectory": ["trajectory_msgs/msg/JointTrajectory"],
        "/tray_state": ["tray_transport/msg/TrayState"],
        "/object_state": ["tray_transport/msg/ObjectState"],
    }
    pubs = wait_until(lambda: (lambda d: d if all(k in d for k in want) else None)(
        _by_node(ros, ros.node.get_publisher_names_and_types_by_node)()), 30, "the node's publishers")
    for topic, types in want.items():
        assert pubs[topic] == types, (topic, pubs[topic])
    subs = wait_until(lambda: (lambda d: d if "/joint_states" in d else None)(
        _by_node(ros, ros.node.get_subscriber_names_and_types_by_node)()), 30, "the node's /joint_states subscription")
    assert subs["/joint_states"] == ["sensor_msgs/msg/JointState"]
