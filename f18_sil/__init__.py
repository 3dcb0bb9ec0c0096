"""f18-sil: software-in-the-loop toolkit for robust nonlinear trajectory control of an F/A-18 model."""

from __future__ import annotations

import os
from collections.abc import MutableMapping

__version__ = "0.1.0"

#: the environment of the processes the tool starts for itself (the command, the nodes of a launch, a campaign's
#: workers), each key unless the user set it: one BLAS thread. The laws' matrices are 3x3 and 4x4; OpenBLAS's other
#: threads only spin for a while after numpy's import, taking CPU from the other processes of a launch
#: (docs/PERFORMANCE.md)
PROCESS_ENV = {"OPENBLAS_NUM_THREADS": "1"}


def own_process(env: MutableMapping[str, str] | None = None) -> None:
    """Put :data:`PROCESS_ENV` into this process's environment (where the user has not set a key), before numpy is
    imported: OpenBLAS reads it when it loads. Child processes inherit it. ``env``: a child's environment instead."""
    env = os.environ if env is None else env
    for key, value in PROCESS_ENV.items():
        env.setdefault(key, value)
