"""Weight files of the compensator's network: a strict reader and an atomic writer (ROS-free).

Format ``nnref-weights-1``, a JSON object with exactly these keys::

    {"format": "nnref-weights-1", "inputs": n, "hidden": h, "outputs": m,
     "w1": h rows of n + 1 numbers, "w2": m rows of h + 1 numbers}

W1 and W2 of eqs. (23)-(24) as ``nnref.core.network.NeuralNetwork`` holds them (the last column
multiplies the bias input 1).

Reading trusts nothing in the file: it must be a regular file (no device such as /dev/zero, no
FIFO, no directory) of at most ``MAX_FILE_BYTES``, checked with fstat on the opened file before
reading and again while reading (a bounded read); valid UTF-8 JSON without NaN/Infinity, nested
no deeper than its schema, integers of at most ``MAX_INTEGER_DIGITS`` digits; numbers only
(JSON booleans and strings are not numbers), finite; shapes exactly those of the
NetworkConfig. Any problem raises ``WeightsFileError`` with one line naming the file and the
problem. The magnitude bound is the compensator's weight-norm bound
(``EnvelopeConfig.max_weight_norm``), checked by ``ReferenceCompensator.load_weights``.

Writing is atomic: a temporary file in the target's directory is written, flushed and fsynced,
then renamed over the target (``os.replace``) and the directory fsynced. A failed write (a full
disk) removes the temporary file, leaves an existing target unchanged and raises the OSError.
"""

import json
import math
import os
import stat
import tempfile

FORMAT = 'nnref-weights-1'
KEYS = ('format', 'inputs', 'hidden', 'outputs', 'w1', 'w2')
MAX_FILE_BYTES = 1 << 20
"""Largest weight file read [bytes]; the largest network (1000 hidden units) needs ~0.3 MB."""
MAX_INTEGER_DIGITS = 20
"""Longest integer literal accepted [digits] (a 400-digit integer is no weight)."""


class WeightsFileError(ValueError):
    """A weight file cannot be used; the message is one line naming the file and the problem."""


def _reject_constant(name):
    raise ValueError(f'{name} is not a finite number')


def _parse_int(text):
    digits = len(text.lstrip('-'))
    if digits > MAX_INTEGER_DIGITS:
        raise ValueError(f'an integer of {digits} digits (at most {MAX_INTEGER_DIGITS})')
    return int(text)


def _read_bounded(path):
    """Return the bytes of a regular file of at most MAX_FILE_BYTES."""
    # O_NONBLOCK: opening a FIFO without a writer must not block; fstat then refuses it.
    fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_CLOEXEC)
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            raise WeightsFileError(f'cannot read weights from {path}: not a regular file '
                                   '(a device, FIFO or directory)')
        if info.st_size > MAX_FILE_BYTES:
            raise WeightsFileError(f'cannot read weights from {path}: {info.st_size} bytes, '
                                   f'more than the {MAX_FILE_BYTES} bytes a weight file has')
        chunks, size = [], 0
        while size <= MAX_FILE_BYTES:
            chunk = os.read(fd, MAX_FILE_BYTES + 1 - size)
            if not chunk:
                break
            chunks.append(chunk)
            size += len(chunk)
        if size > MAX_FILE_BYTES:
            raise WeightsFileError(f'cannot read weights from {path}: it grew beyond '
                                   f'{MAX_FILE_BYTES} bytes while being read')
        return b''.join(chunks)
    finally:
        os.close(fd)


def _matrix(path, data, key, rows, columns):
    """Return data[key] as rows x columns floats; raise WeightsFileError otherwise."""
    value = data[key]
    if not isinstance(value, list) or len(value) != rows:
        raise WeightsFileError(f'weights in {path}: {key!r} must be a list of {rows} rows')
    matrix = []
    for i, row in enumerate(value):
        if not isinstance(row, list) or len(row) != columns:
            raise WeightsFileError(f'weights in {path}: {key}[{i}] must be a list of '
                                   f'{columns} numbers')
        for j, x in enumerate(row):
            # type(), not isinstance(): a JSON boolean is a bool, which is an int subclass.
            if type(x) not in (int, float):
                raise WeightsFileError(f'weights in {path}: {key}[{i}][{j}] = {x!r:.40} is '
                                       'not a number')
            if not math.isfinite(x):
                raise WeightsFileError(f'weights in {path}: {key}[{i}][{j}] is not finite')
        matrix.append([float(x) for x in row])
    return matrix


def read_weights(path, network):
    """Return (W1, W2) of a weight file for a network of config ``network``.

    Raises WeightsFileError (a ValueError) with one line for anything but a valid file of
    exactly this network's shape (see the module docstring for the checks).
    """
    path = os.fspath(path)
    try:
        raw = _read_bounded(path)
    except OSError as error:
        raise WeightsFileError(f'cannot read weights from {path}: '
                               f'{error.strerror or error}') from None
    try:
        data = json.loads(raw.decode('utf-8'), parse_constant=_reject_constant,
                          parse_int=_parse_int)
    except UnicodeDecodeError:
        raise WeightsFileError(f'cannot read weights from {path}: not UTF-8 text') from None
    except RecursionError:
        raise WeightsFileError(f'cannot read weights from {path}: JSON nested far deeper '
                               'than a weight file') from None
    except ValueError as error:
        raise WeightsFileError(f'cannot read weights from {path}: {error}') from None
    if not isinstance(data, dict):
        raise WeightsFileError(f'weights in {path}: expected a JSON object with the keys '
                               f'{", ".join(KEYS)}')
    missing = [key for key in KEYS if key not in data]
    unknown = sorted(set(data) - set(KEYS))
    if missing or unknown:
        problem = (f'lacks {", ".join(missing)}' if missing else
                   f'has unknown keys {", ".join(unknown)}')
        raise WeightsFileError(f'weights in {path}: {problem} (format {FORMAT}: '
                               f'{", ".join(KEYS)})')
    if data['format'] != FORMAT:
        raise WeightsFileError(f'weights in {path}: format {data["format"]!r:.40}, expected '
                               f'{FORMAT!r}')
    shape = (network.inputs, network.hidden, network.outputs)
    found = tuple(data[key] for key in ('inputs', 'hidden', 'outputs'))
    if any(type(n) is not int for n in found) or found != shape:
        raise WeightsFileError(
            f'weights in {path} are for a {"-".join(str(n)[:20] for n in found)} network '
            f'(inputs-hidden-outputs), this one is {"-".join(str(n) for n in shape)}')
    w1 = _matrix(path, data, 'w1', network.hidden, network.inputs + 1)
    w2 = _matrix(path, data, 'w2', network.outputs, network.hidden + 1)
    return w1, w2


def _new_file_mode():
    # The mode open() would give a new file: 0o666 less the umask (read by setting it back).
    umask = os.umask(0o022)
    os.umask(umask)
    return 0o666 & ~umask


def write_weights(path, network, w1, w2):
    """Write (W1, W2) of a network of config ``network`` to ``path`` atomically.

    The target is replaced only by a complete, fsynced file; on any failure (OSError, e.g.
    ENOSPC, or ValueError for non-finite weights) the temporary file is removed, an existing
    target is left as it was, and the error is raised.
    """
    path = os.path.abspath(os.fspath(path))
    text = json.dumps({'format': FORMAT, 'inputs': network.inputs, 'hidden': network.hidden,
                       'outputs': network.outputs, 'w1': w1, 'w2': w2}, indent=1,
                      allow_nan=False) + '\n'
    directory, name = os.path.split(path)
    try:
        mode = stat.S_IMODE(os.stat(path).st_mode)
    except FileNotFoundError:
        mode = _new_file_mode()
    fd, temporary = tempfile.mkstemp(prefix=f'.{name}.', suffix='.tmp', dir=directory)
    try:
        with os.fdopen(fd, 'w', encoding='utf-8') as stream:
            stream.write(text)
            stream.flush()
            os.fchmod(stream.fileno(), mode)
            os.fsync(stream.fileno())
        os.replace(temporary, path)
    except BaseException:
        try:
            os.unlink(temporary)
        except OSError:
            pass
        raise
    directory_fd = os.open(directory, os.O_RDONLY | os.O_DIRECTORY)
    try:
        os.fsync(directory_fd)
    finally:
        os.close(directory_fd)
