"""The arithmetic of a run (``LearnerConfig.numerics``): numpy's, or the same bits on
every machine.

:mod:`.arithmetic` names the two sets of functions a run calls; :mod:`.portable` and
:mod:`.tanh` are the portable elementwise functions, :mod:`.linalg` the portable linear
algebra and :mod:`.normal` numpy's normal draws, compiled.  The floor of the core: it
imports nothing else of it.
"""

from .arithmetic import NATIVE, NUMERICS, PORTABLE, Numerics, numerics, warm
from .normal import standard_normal

__all__ = ["NATIVE", "NUMERICS", "PORTABLE", "Numerics", "numerics", "standard_normal", "warm"]
