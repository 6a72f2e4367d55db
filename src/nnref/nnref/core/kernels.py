"""Choosing between a Python reference and its compiled twin (``_rk4.c``, ``_network.c``)."""

KERNELS = ('auto', 'c', 'python')


def choose(kernel, compiled, name):
    """Return 'c' or 'python' for a requested ``kernel`` ('auto', 'c' or 'python').

    compiled: the imported extension module, or None when it was not built; name: its dotted
    name for the error. 'auto' takes the compiled twin when it is there; 'c' insists on it.
    """
    if kernel not in KERNELS:
        raise ValueError(f'kernel must be one of {KERNELS}, got {kernel!r}')
    if kernel == 'c' and compiled is None:
        raise RuntimeError(f'the compiled kernel {name} is not built (run scripts/setup.sh, '
                           'which colcon-builds it)')
    return 'python' if kernel == 'python' or compiled is None else 'c'
