"""The decorators of the hot loop's compiled code: :func:`kernel`, :func:`stage` and :func:`inner_stage`.

A tick calls the stages of the flight stack (reference, world, gait, sensors, filter, autopilot, integrator) from a
compiled kernel, the loop's entry point. They allocate nothing: every array comes in as an argument. Numba's
reference counting (NRT incref/decref, a function call each) then buys nothing, yet it cost 575 of the autopilot
step's 941 ns (measured on this project's 2-core machine: the same step compiled with and without it, identical
outputs), so all three decorators compile without it (numba's ``_nrt`` flag): code that tried to allocate would fail
to compile, so the rule is enforced, not hoped for. Without reference counting a function may not return an array
(not even a view of an argument): it writes into arrays it is given.

How the loop is compiled decides the cold start (docs/sitl.md, "Cold start"). Each stage is compiled once, as a
function of its own, and its machine code is linked into its callers, where LLVM inlines it (``forceinline``, LLVM's
``alwaysinline``): the loop runs as one function, as fast as when numba inlined the stages (``inline="always"``),
which instead re-typed and re-lowered every callee at every call site and made the closed loop take minutes to
compile. :func:`inner_stage` is a stage that only compiled code calls: it gets no CPython wrapper (the wrapper of a
function taking the loop's tuples of arrays costs seconds to compile), and calling it from Python raises
``TypeError``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from numba import config, njit
from numba.core.registry import CPUDispatcher

#: The options of every compiled function of the loop (an ``@overload`` of it takes the same).
OPTIONS: dict[str, Any] = {"cache": True, "error_model": "numpy", "_nrt": False}

#: ``@kernel``: an entry point of compiled code, called from Python (not inlined anywhere).
kernel = njit(**OPTIONS)
#: ``@stage``: a function the kernels call, inlined into them; callable from Python too (tests, offline tools).
stage = njit(**OPTIONS, forceinline=True)


class _CompiledOnly(CPUDispatcher):
    """A dispatcher without a CPython wrapper: calling it from Python would jump to no code at all."""

    def __call__(self, *args, **kwargs):
        raise TypeError(
            f"{self.py_func.__module__}.{self.py_func.__qualname__} is an inner stage of the compiled "
            "loop: it can be called from compiled code only"
        )


def inner_stage(function: Callable) -> Callable:
    """``@inner_stage``: a stage only compiled code calls (see the module docstring)."""
    # no_cpython_wrapper is numba-internal, so its type stubs do not list it
    dispatcher = njit(**OPTIONS, forceinline=True, no_cpython_wrapper=True)(function)  # type: ignore[call-overload]
    if not config.DISABLE_JIT:  # type: ignore[attr-defined]  # set by numba's config reader at import
        dispatcher.__class__ = _CompiledOnly
    return dispatcher
