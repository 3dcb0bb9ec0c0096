"""The reference node: Eq. (44) and Eq. (1) (f18_refgen.core.stepper.ReferenceStepper), one outer period ahead
of the plant; for tools, the whole reference path (latched, at start) and the tracking error at each odom."""

from __future__ import annotations

from typing import Any

import numpy as np
from rclpy.serialization import deserialize_message

from f18_sil.core.closed_loop import reference_stepper
from f18_sil.core.wire_units import to_si
from f18_sil.ros import interfaces as itf
from f18_sil.ros.nodes.base import F18Node
from f18_sil.ros.wire import BlockWire, ClockWire, OdometryWire, TrackingErrorWire


class ReferenceNode(F18Node):
    """Eq. (44) and Eq. (1) (f18_refgen.core.stepper.ReferenceStepper), one outer period ahead of the plant: block b
    holds the plant steps [b n_outer, (b + 1) n_outer) (the last block ends at the last step)."""

    role = "reference"

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.next_block = 0
        self.n_blocks = self.sched.n_reference_blocks
        self.pub_ref = self._pub("reference")
        self.pub_error = self._pub("tracking_error")
        self.pub_path = self._pub("reference_path")
        self.ref_wire = BlockWire("reference", rows=self.reference_block_rows)
        self.clock_wire, self.odom_wire, self.error_wire = ClockWire(), OdometryWire(), TrackingErrorWire()
        self._sub("/clock", self._on_clock)
        self._sub("odom", self._on_odom)
        self.X1r_m: dict[int, np.ndarray] = {}  # the reference position [m] of the outer steps published, until used
        self.odom_m: dict[int, np.ndarray] = {}  # positions [m] of odoms that came before their reference row
        self._publish_path()

    MAX_PATH_POSES = 1000  # a path message of about 80 kB (a pose per outer period of a 400 s run would be 1.6 MB)

    def _publish_path(self) -> None:
        """The reference at every outer step (every few, for at most MAX_PATH_POSES) and the last, from a generator
        of its own (the same rows)."""
        rows = to_si("reference", reference_stepper(self.cfg, self.engine).next_rows(self.n_steps + 1))
        stride = self.n_outer * -(-(self.n_steps // self.n_outer + 1) // self.MAX_PATH_POSES)
        ks = sorted(set(range(0, self.n_steps + 1, stride)) | {self.n_steps})
        self.pub_path.publish(itf.path_msg(0, rows[ks, 2:5], [k * self.dt_ns for k in ks]))

    def _on_clock(self, raw: bytes) -> None:
        got = self.clock_wire.decode(raw)
        t_ns = got[0] if got is not None else itf.from_time_msg(deserialize_message(raw, itf.TOPICS["/clock"][0]).clock)
        k = t_ns // self.dt_ns
        ahead = min(k // self.n_outer + 1, self.n_blocks - 1)  # the block of the next outer period
        while self.next_block <= ahead:
            _, n = self.sched.reference_block(self.next_block)
            rows = to_si("reference", self.stepper.next_rows(n))
            for row in rows:
                if int(row[1]) % self.n_outer == 0 or int(row[1]) == self.n_steps:
                    self.X1r_m[int(row[1])] = row[2:5].copy()
            self.pub_ref.publish(self.ref_wire.encode(rows))
            self.next_block += 1
        for k_odom in [j for j in self.odom_m if j in self.X1r_m]:  # odom and /clock are different topics
            self._publish_error(k_odom, self.odom_m.pop(k_odom))

    def _on_odom(self, raw: bytes) -> None:
        got = self.odom_wire.decode(raw)
        if got is None:  # not in the layout the plant writes: rclpy's deserializer reads it
            m = deserialize_message(raw, itf.TOPICS["odom"][0])
            p = m.pose.pose.position
            got = itf.from_time_msg(m.header.stamp), (p.x, p.y, p.z)
        k = got[0] // self.dt_ns
        position = np.asarray(got[1][:3], dtype=float)
        if k in self.X1r_m:
            self._publish_error(k, position)
        else:
            self.odom_m[k] = position

    def _publish_error(self, k: int, position_m: np.ndarray) -> None:
        self.pub_error.publish(self.error_wire.encode(k * self.dt_ns, position_m - self.X1r_m.pop(k)))
