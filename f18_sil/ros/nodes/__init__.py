"""The four rclpy nodes of the graph, one per file; each wraps one core stepper: messages in, core call, messages out
(see :mod:`f18_sil.ros.nodes.plant` for the lockstep protocol)."""

from f18_sil.ros.nodes.base import F18Node
from f18_sil.ros.nodes.inner import InnerNode
from f18_sil.ros.nodes.outer import OuterNode
from f18_sil.ros.nodes.plant import PlantNode
from f18_sil.ros.nodes.reference import ReferenceNode
from f18_sil.ros.nodes.stats import LoopStats

NODE_CLASSES = {"plant": PlantNode, "reference": ReferenceNode, "outer": OuterNode, "inner": InnerNode}
__all__ = ["F18Node", "InnerNode", "LoopStats", "NODE_CLASSES", "OuterNode", "PlantNode", "ReferenceNode"]
