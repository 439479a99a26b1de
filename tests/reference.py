"""Plain-NumPy reference implementations that the Rust kernels are tested against.

Written for clarity, not speed: each function follows the paper's or method.md's formula
directly so that a disagreement points at the Rust code.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

# --- texture ---------------------------------------------------------------------------------

# --- geometry --------------------------------------------------------------------------------

# --- estimate --------------------------------------------------------------------------------
