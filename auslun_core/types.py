"""Array and scalar type aliases shared by the whole package (one definition each).

Pure: imports numpy only.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

#: a float64 array (vectors in metres or radians, matrices, covariances: the name of the
#: variable holding it says its frame and unit)
FloatArray = NDArray[np.float64]

__all__ = ["FloatArray"]
