"""The project's named exceptions, for the application layer: they are defined in the bottom layer,
:mod:`f18_sim.core.errors`, which the model and controller packages import."""

from f18_sim.core.errors import (DivergenceError, F18SilError, ParameterError, ScenarioError,  # noqa: F401
                                 SingularInputMatrixError, out_of_range)
