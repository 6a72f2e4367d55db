"""The kernel convention: one plain Python function per formula, compiled into the fast path.

``@kernel`` marks a per-step function of the core (docs: /work/notes/speed_design.md, and
docs/benchmarks.md): a function over floats, ints, bools, tuples of floats and small float
containers (Python lists in the object path, numpy float64 arrays in the fused path), in the
subset of Python that numba compiles in nopython mode. The decorator returns the function
itself: the classes of ``nnref.core`` call it as plain Python (the reference path, and all a
ROS node runs: no numba import, nothing to compile). ``nnref.core.fused`` (the fast path,
``simulate(path='fused')``) registers every kernel with numba when it is imported
(``register_all``), so the same bodies are compiled into its closed loop.

Sums of products are the exception: their reference is CPython's ``sum`` (``dot``,
``dot_first``, ``column_dot``, ``sum_of_squares``: ``sum(map(mul, ...))`` as the code always
had, fast in CPython), and numba compiles an equivalent (``compiled_as``, registered by
``fused`` in their place) that adds exactly as ``sum`` adds floats: plain left-to-right
addition up to 3.11, Neumaier's compensated addition from 3.12
(tests/core/test_core_fused.py checks them against ``sum``).
"""

import hashlib
from itertools import chain, islice
import math
from operator import mul
import os
import sys

KERNELS = []
"""Every function decorated with ``kernel``, in definition order."""
COMPILED = {}
"""{sum function: its compiled equivalent} (``compiled_as``)."""
NEUMAIER = sys.version_info >= (3, 12)
"""CPython's ``sum`` of floats is compensated (Neumaier) from 3.12 on."""


def kernel(function):
    """Mark ``function`` as a kernel (module docstring); return it unchanged."""
    KERNELS.append(function)
    return function


def compiled_as(function):
    """Declare the decorated kernel the compiled equivalent of the plain ``function``."""
    def register(equivalent):
        COMPILED[function] = kernel(equivalent)
        return equivalent
    return register


def dot(a, b):
    """Return the sum of the products a[i] * b[i] (``sum``)."""
    return sum(map(mul, a, b))


def dot_first(a, b, n):
    """Return the sum of the products a[i] * b[i] for i < n, n >= 1 (``sum``)."""
    return sum(map(mul, islice(a, n), b))


def column_dot(a, rows, i):
    """Return the sum of the products a[j] * rows[j][i] (``sum``)."""
    return sum(map(mul, a, [row[i] for row in rows]))


def sum_of_squares(rows, more_rows):
    """Return the sum over the rows of both matrices of each row's sum of squares (``sum``)."""
    return sum(sum(map(mul, row, row)) for row in chain(rows, more_rows))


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


@compiled_as(dot_first)
def _dot_first(a, b, n):
    f, c = 0.0 + a[0] * b[0], 0.0  # sum() starts from the int 0: 0 + x (-0.0 becomes 0.0)
    for i in range(1, n):
        f, c = sum_add(f, c, a[i] * b[i])
    return sum_end(f, c)


@compiled_as(dot)
def _dot(a, b):
    return _dot_first(a, b, len(a))


@compiled_as(column_dot)
def _column_dot(a, rows, i):
    f, c = 0.0 + a[0] * rows[0][i], 0.0
    for j in range(1, len(a)):
        f, c = sum_add(f, c, a[j] * rows[j][i])
    return sum_end(f, c)


@compiled_as(sum_of_squares)
def _sum_of_squares(rows, more_rows):
    f, c = 0.0 + _dot(rows[0], rows[0]), 0.0
    for i in range(1, len(rows)):
        f, c = sum_add(f, c, _dot(rows[i], rows[i]))
    for j in range(len(more_rows)):
        f, c = sum_add(f, c, _dot(more_rows[j], more_rows[j]))
    return sum_end(f, c)


def source_files():
    """Return the sorted source files of every kernel (what a compiled kernel depends on)."""
    return sorted({os.path.realpath(sys.modules[f.__module__].__file__) for f in KERNELS})


def source_stamp(*more):
    """Return a hash of the contents of every kernel's source file (and of the files ``more``)."""
    digest = hashlib.sha256()
    for path in source_files() + sorted(os.path.realpath(p) for p in more):
        with open(path, 'rb') as f:
            digest.update(path.encode() + b'\0' + f.read())
    return digest.hexdigest()
