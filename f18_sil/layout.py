"""The row layout of the project's Float64MultiArray blocks and labelled arrays: ``layout.dim``'s last dimension is
the row width. Shared by the nodes (:mod:`f18_sil.ros.interfaces`) and the bag reader (:mod:`f18_sil.bag`), which
must not need rclpy."""

from __future__ import annotations

from typing import Any

import numpy as np


def array_rows(decoded: Any, error: type[Exception] = ValueError) -> np.ndarray:
    """The rows of a decoded Float64MultiArray, shape (n, width); ``error`` when the values do not divide into rows
    of the width its layout states."""
    d = np.asarray(decoded.data, dtype=float)
    dims = decoded.layout.dim
    m = int(dims[-1].size) if dims else d.size
    if m < 2 or d.size % m:
        raise error(f"a Float64MultiArray of {d.size} values does not divide into rows of {m}")
    return d.reshape(-1, m)
