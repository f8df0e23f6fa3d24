"""LLVM function attributes for the compiled kernels: wide vectors, inlining.

:func:`always_inline` makes LLVM inline a small ``@njit`` function into every
compiled caller (below). :func:`wide_vectors` lets LLVM use the CPU's widest
vectors (AVX-512) in a compiled function.

On x86 CPUs with AVX-512 LLVM prefers 256-bit vectors by default (its
``prefer-256-bit`` tuning: wide vectors can lower the clock of older CPUs).
The batch kernel's lane loops are bound by their instruction count, not by the
clock, so 512-bit vectors (8 configurations per instruction instead of 4) make
them faster (docs/performance.md). :func:`wide_vectors` called at the top of a
``@njit`` function sets the LLVM function attribute ``"prefer-vector-width"="512"``
on it (the per-function form of ``clang -mprefer-vector-width=512``). On a CPU
without AVX-512 the attribute changes nothing (LLVM never exceeds the legal
width). ``NUMBA_PREFER_VECTOR_WIDTH=256`` in the environment (read when a
function is compiled, part of numba's cache key through the source file's
state, so clear the cache after changing it) keeps LLVM's default.
"""

from __future__ import annotations

import os

from numba import types
from numba.extending import intrinsic

_WIDTH = os.environ.get("NUMBA_PREFER_VECTOR_WIDTH", "512")


@intrinsic
def wide_vectors(typingctx):
    """Mark the calling compiled function ``"prefer-vector-width"="512"`` (no run-time cost)."""

    def codegen(context, builder, sig, args):
        if _WIDTH != "256":
            # llvmlite's FunctionAttributes knows only the enum attributes; a string
            # attribute is valid LLVM IR in the same place of the definition
            set.add(builder.function.attributes, '"prefer-vector-width"="512"')
        return context.get_dummy_value()

    return types.none(), codegen


@intrinsic
def always_inline(typingctx):
    """Mark the calling compiled function ``alwaysinline`` for LLVM (no run-time cost).

    Called first in the body of the small per-step functions (:mod:`vehicle_model._step`)
    and the kernels' building blocks. LLVM then inlines the function's machine-level code
    into every compiled caller, before its loop vectoriser runs, so the lane loops
    vectorise exactly as with numba's own ``inline="always"``, and the floating-point
    operations are the same. numba's ``inline="always"`` instead copies the function's
    numba IR into each caller, where it is typed and lowered again for every caller and
    variant: that doubled the batch kernels' cold compilation (docs/performance.md).
    """

    def codegen(context, builder, sig, args):
        builder.function.attributes.add("alwaysinline")
        return context.get_dummy_value()

    return types.none(), codegen
