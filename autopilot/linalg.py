"""Small dense linear algebra for the hot loop: a 4×4 solve that allocates nothing and reports the determinant."""

from __future__ import annotations

import numpy as np

from autopilot.kernel import inner_stage


@inner_stage
def solve4(matrix: np.ndarray, rhs: np.ndarray, work: np.ndarray, out: np.ndarray) -> float:
    """Solve ``matrix @ out = rhs`` (4×4) by Gaussian elimination with partial pivoting; return det(matrix).

    ``work`` is caller-owned scratch of shape (4, 5); ``matrix`` and ``rhs`` are not modified. When the matrix is
    exactly singular the determinant is 0 and ``out`` is left as NaN.
    """
    for r in range(4):
        for c in range(4):
            work[r, c] = matrix[r, c]
        work[r, 4] = rhs[r]
    det = 1.0
    for col in range(4):
        pivot = col
        best = abs(work[col, col])
        for r in range(col + 1, 4):
            if abs(work[r, col]) > best:
                best = abs(work[r, col])
                pivot = r
        if best == 0.0:
            for r in range(4):
                out[r] = np.nan
            return 0.0
        if pivot != col:
            for c in range(5):
                tmp = work[col, c]
                work[col, c] = work[pivot, c]
                work[pivot, c] = tmp
            det = -det
        diag = work[col, col]
        det *= diag
        for r in range(col + 1, 4):
            factor = work[r, col] / diag
            for c in range(col, 5):
                work[r, c] -= factor * work[col, c]
    for r in range(3, -1, -1):
        value = work[r, 4]
        for c in range(r + 1, 4):
            value -= work[r, c] * out[c]
        out[r] = value / work[r, r]
    return det
