"""Each node as a ROS tool lists it: /f18/<role> (not /f18/f18_<role>), reading exactly the topics
f18_sil.ros.interfaces.SUBSCRIBES names and writing those TOPICS says it writes."""

from __future__ import annotations

import pytest

from f18_sil.ros import interfaces as itf
from f18_sil.ros.launch import domain_lease


def _full(topic: str) -> str:
    return topic if topic.startswith("/") else f"{itf.NAMESPACE}/{topic}"


@pytest.mark.parametrize("role", ["plant", "reference", "outer", "inner"])
def test_a_node_is_named_by_its_role_and_uses_the_declared_topics(role):
    import rclpy

    from f18_sil.ros.nodes import NODE_CLASSES

    with domain_lease() as domain:
        ctx = rclpy.Context()
        rclpy.init(context=ctx, domain_id=domain)
        try:
            node = NODE_CLASSES[role](context=ctx, cli_args=["--ros-args", "-r", f"__ns:={itf.NAMESPACE}"])
            try:
                assert node.get_fully_qualified_name() == f"{itf.NAMESPACE}/{role}"
                subs = {s.topic_name for s in node.subscriptions} - {"/parameter_events"}
                pubs = {p.topic_name for p in node.publishers} - {"/parameter_events", "/rosout"}
                assert subs == {_full(t) for t in itf.SUBSCRIBES[role]}
                want = {_full(t) for t, v in itf.TOPICS.items() if v[2] in (role, "every node")}
                assert pubs == want  # the plant announces its publishers on ready too
            finally:
                node.destroy_node()
        finally:
            rclpy.try_shutdown(context=ctx)
