"""The kernel convention: one plain Python function per formula, compiled into the fast path.

``@kernel`` marks a per-step function of the core (docs: /work/notes/speed_design.md, and
docs/benchmarks.md): a function over floats, ints, bools, tuples of floats and small float
containers (Python lists in the object path, numpy float64 arrays in the fused path), in the
subset of Python that numba compiles in nopython mode. The decorator returns the function
itself: the classes of ``nnref.core`` call it as plain Python (the reference path, and all a
ROS node runs: no numba import, nothing to compile). ``nnref.core.fused`` (the fast path,
``simulate(path='fused')``) registers every kernel with numba when it is imported
(``register_all``), so the same bodies are compiled into its closed loop.

``dot`` is the one sum of products of the kernels: it adds like CPython's ``sum`` of floats
(plain left-to-right addition up to 3.11, Neumaier's compensated addition from 3.12), so a
kernel that replaces ``sum(map(mul, a, b))`` keeps its result bit for bit.
"""

import hashlib
import math
import os
import sys

KERNELS = []
"""Every function decorated with ``kernel``, in definition order."""
NEUMAIER = sys.version_info >= (3, 12)
"""CPython's ``sum`` of floats is compensated (Neumaier) from 3.12 on."""


def kernel(function):
    """Mark ``function`` as a kernel (module docstring); return it unchanged."""
    KERNELS.append(function)
    return function


@kernel
def sum_add(f, c, x):
    """Return (f, c) after adding x to the running sum f with compensation c (``sum``)."""
    if not NEUMAIER:
        return f + x, c
    t = f + x
    if abs(f) >= abs(x):
        c += (f - t) + x
    else:
        c += (x - t) + f
    return t, c


@kernel
def sum_end(f, c):
    """Return the sum of ``sum_add``'s running (f, c), as ``sum`` returns it."""
    if NEUMAIER and c != 0.0 and math.isfinite(c):
        return f + c
    return f


@kernel
def dot(a, b, n):
    """Return sum(a[i] * b[i] for i < n), n >= 1, added exactly as CPython's ``sum`` adds."""
    f, c = 0.0 + a[0] * b[0], 0.0  # sum() starts from the int 0: 0 + x (-0.0 becomes 0.0)
    for i in range(1, n):
        f, c = sum_add(f, c, a[i] * b[i])
    return sum_end(f, c)


def source_files():
    """Return the sorted source files of every kernel (what a compiled kernel depends on)."""
    return sorted({os.path.realpath(sys.modules[f.__module__].__file__) for f in KERNELS})


def source_stamp():
    """Return a hash of the contents of every kernel's source file."""
    digest = hashlib.sha256()
    for path in source_files():
        with open(path, 'rb') as f:
            digest.update(path.encode() + b'\0' + f.read())
    return digest.hexdigest()
