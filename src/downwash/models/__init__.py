"""The models stage: short-period frequency responses from a base model and effects.

* :mod:`~downwash.models.base`: model names, the base derivatives and their
  start values, :class:`ShortPeriodModel` and :func:`build_model`;
* :mod:`~downwash.models.terms`: :class:`Context` (aircraft, flight condition,
  ``k_Z``, ``k_M``) and :class:`Terms`, what effects read and write;
* :mod:`~downwash.models.effects`: the effects, each one class that declares
  its facts, and their registry;
* :mod:`~downwash.models.bias`: the ``bias`` effect (output drifts, removed
  from the records rather than modelled);
* :mod:`~downwash.models.longitudinal`: the ``speed-attitude`` effect (airspeed
  and pitch attitude as states, the four-state longitudinal motion);
* :mod:`~downwash.models.fast`: :class:`PreparedModel`, a model bound to a
  frequency grid, with the likelihood's hot path;
* :mod:`~downwash.models.parameters`: :class:`ParameterMap`, free and full
  parameter vectors;
* :mod:`~downwash.models.forms`: dimensional and non-dimensional derivatives.
"""

from downwash.models.base import (
    BASE_DIMENSIONAL,
    BASE_NONDIMENSIONAL,
    BASE_START,
    BASE_START_DIMENSIONAL,
    MODEL_NAMES,
    OUTPUTS,
    ShortPeriodModel,
    build_model,
    document_units,
    parameter_unit,
    parameter_units,
)
from downwash.models.bias import Bias  # registers the bias effect
from downwash.models.fast import PreparedModel
from downwash.models.forms import DIMENSIONAL_OF, derivative_forms
from downwash.models.longitudinal import SpeedAttitude  # registers speed-attitude
from downwash.models.parameters import ParameterMap
from downwash.models.terms import Context, Terms

__all__ = [
    "BASE_DIMENSIONAL",
    "BASE_NONDIMENSIONAL",
    "BASE_START",
    "BASE_START_DIMENSIONAL",
    "Bias",
    "Context",
    "DIMENSIONAL_OF",
    "MODEL_NAMES",
    "OUTPUTS",
    "ParameterMap",
    "PreparedModel",
    "ShortPeriodModel",
    "SpeedAttitude",
    "Terms",
    "build_model",
    "derivative_forms",
    "document_units",
    "parameter_unit",
    "parameter_units",
]
