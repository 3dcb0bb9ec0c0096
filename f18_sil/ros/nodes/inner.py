"""The inner-loop node: Eqs. (31)-(43) (f18_inner_ctrl.core.stepper.InnerStepper) at the inner rate."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from rclpy.exceptions import ParameterException
from rclpy.serialization import deserialize_message

from f18_sil.core import scenario as sc
from f18_sil.core.schedule import inner_fires, outer_fires
from f18_sil.core.wire_units import STATE_SCALE
from f18_sil.ros import interfaces as itf
from f18_sil.ros import rosparams
from f18_sil.ros.nodes.base import F18Node, _skip_to_newest
from f18_sil.ros.wire import BlockWire, OmegaWire, SurfaceWire


class InnerNode(F18Node):
    """Eqs. (31)-(43) (f18_inner_ctrl.core.stepper.InnerStepper) at the inner rate, on state(k) [+ omega_v(k)]."""

    role = "inner"

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.pub_surface = self._pub("surface_cmd")
        # fault injection (scripts/fault_campaign.py): a nan command at this step (-1: never)
        try:
            self.inject_nan_k = rosparams.declare_node_params(self, self.role)["inject_nan_command_at_step"]
        except ParameterException as exc:
            raise sc.ScenarioError(f"ROS parameter refused: {exc}") from exc
        self.state_wire = BlockWire("state", rows=self.state_block_rows)
        self.surface_wire = SurfaceWire()
        self._sub("state", self._on_state)
        self.omega_wire = OmegaWire()
        self._sub("omega_v_cmd", self._on_omega)
        self.states: dict[int, np.ndarray] = {}
        self.omegas: dict[int, np.ndarray] = {}
        self.next_k = 0

    def _on_state(self, raw: bytes) -> None:
        row = self.state_wire.read(raw)[-1]
        k = int(row[1])
        if inner_fires(self.sched, k) and k >= self.next_k:
            self.states[k] = row[2:15] / STATE_SCALE  # from the wire's SI
            self._run()

    def _on_omega(self, raw: bytes) -> None:
        got = self.omega_wire.decode(raw)
        if got is None:  # not in the layout the outer node writes: rclpy's deserializer reads it
            msg = deserialize_message(raw, itf.TOPICS["omega_v_cmd"][0])
            got = itf.from_time_msg(msg.header.stamp), (msg.vector.x, msg.vector.y, msg.vector.z)
        k = got[0] // self.dt_ns
        if k >= self.next_k:
            self.omegas[k] = np.array(got[1], dtype=float)
            self._run()

    def _run(self) -> None:
        _skip_to_newest(self, self.states, extra=self.omegas)
        k = self.next_k
        while k in self.states and (not outer_fires(self.sched, k) or k in self.omegas):
            x = self.sensors.state(k, self.states.pop(k))
            t = k * self.dt_s
            if outer_fires(self.sched, k):
                self.stepper.on_outer(self.omegas.pop(k), t)
            delta = self.stepper.update(x, t)
            if k == self.inject_nan_k:
                delta = np.full(3, math.nan)
            self.pub_surface.publish(self.surface_wire.encode(k * self.dt_ns, delta))
            k += self.n_inner
            self.next_k = k
