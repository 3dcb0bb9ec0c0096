"""The outer-loop node: Eqs. (12), (21) (f18_outer_ctrl.core.stepper.OuterStepper) at the outer rate."""

from __future__ import annotations

from typing import Any

import numpy as np

from f18_sil.core.errors import F18SilError
from f18_sil.core.schedule import outer_fires
from f18_sil.core.wire_units import SCALE, from_si
from f18_sil.ros.nodes.base import F18Node, _skip_to_newest
from f18_sil.ros.wire import BlockWire, OmegaWire


class OuterNode(F18Node):
    """Eqs. (12), (21) (f18_outer_ctrl.core.stepper.OuterStepper) at the outer rate, on state(k) + reference(k)."""

    role = "outer"

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.use_design_accel = self.cfg.accel_source == "design"
        self.pub_omega = self._pub("omega_v_cmd")
        self.pub_thrust = self._pub("thrust_rate_cmd")
        self.omega_wire = OmegaWire()
        self.thrust_wire = BlockWire("thrust_rate_cmd", labelled=True, rows=(1,))
        self._thrust_si = SCALE["thrust_rate_cmd"]
        self.outer_state_wire = BlockWire("outer_state", labelled=True, rows=(1,))
        self._sub("outer_state", self._on_state)
        self.ref_wire = BlockWire("reference", rows=self.reference_block_rows)
        self._sub("reference", self._on_reference)
        self.states: dict[int, np.ndarray] = {}
        self.refs: dict[int, Any] = {}
        self.next_k = 0

    def _on_state(self, raw: bytes) -> None:
        row = self.outer_state_wire.read(raw)[-1]
        k = int(row[1])
        if outer_fires(self.sched, k) and k >= self.next_k:
            self.states[k] = from_si("outer_state", row)
            self._run()

    def _on_reference(self, raw: bytes) -> None:
        row = from_si("reference", self.ref_wire.read(raw)[0])  # a block starts at an outer step
        k = int(row[1])
        if outer_fires(self.sched, k) and k >= self.next_k:
            self.refs[k] = row[2:14].reshape(4, 3)
            self._run()

    def _run(self) -> None:
        _skip_to_newest(self, self.states, extra=self.refs)
        k = self.next_k
        while k in self.states and k in self.refs:
            d = self.states.pop(k)
            ref = self.refs.pop(k)
            x = self.sensors.state(k, d[2:15])
            accel = None if self.use_design_accel else self.sensors.accel(k, d[15:18])
            try:
                out = self.stepper.update(x, ref, accel)
            except F18SilError as exc:  # e.g. B_s singular: say so; the plant's watchdog ends the run
                self.get_logger().error(f"outer law failed at step {k}: {exc}")
                return
            t_ns = k * self.dt_ns
            self.pub_omega.publish(self.omega_wire.encode(t_ns, out.u_c[1:]))
            self.pub_thrust.publish(self.thrust_wire.encode(np.array([k * self.dt_s, k, out.u_c[0], *out.s1])
                                                            * self._thrust_si))
            k += self.n_outer
            self.next_k = k
