"""Usik's mechanochemistry on the gastrocnemius solids (our closure; DESIGN 4.7).

- :mod:`.parameters`: :class:`UsikParameters` from ``assets/usik.toml`` (every value sourced);
- :mod:`.model`: states, the four reactions, rate laws and stress;
- :mod:`.reference`: the NumPy reference of the exact per-substep integrator (the C++
  kernel ``_native.usik_integrate`` does the same);
- :mod:`.integrate`: :func:`simulate`, the time-major :class:`UsikResult`.
"""

from .integrate import UsikError, UsikResult, integrate_states, rest_state, simulate, substeps
from .parameters import UsikParameterError, UsikParameters, load_usik_parameters

__all__ = ["UsikError", "UsikParameterError", "UsikParameters", "UsikResult", "integrate_states",
           "load_usik_parameters", "rest_state", "simulate", "substeps"]
