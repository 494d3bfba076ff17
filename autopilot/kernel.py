"""The decorator of the hot loop's compiled entry points.

A tick calls a few compiled kernels (the autopilot's step, the integrator's step, the closed loop around them). They
allocate nothing: every array comes in as an argument. Numba's reference counting (NRT incref/decref, a function call
each) then buys nothing, yet it cost 575 of the autopilot step's 941 ns (measured on this project's 2-core machine:
the same step compiled with and without it, identical outputs). :func:`kernel` compiles without it (numba's ``_nrt``
compiler flag); a kernel that tried to allocate would fail to compile, so the rule is enforced, not hoped for. Only
the entry points carry it: the functions they inline are compiled as part of them.
"""

from __future__ import annotations

from numba import njit

#: ``@kernel`` = ``@njit(cache=True, error_model="numpy")`` without reference counting (see the module docstring).
kernel = njit(cache=True, error_model="numpy", _nrt=False)
