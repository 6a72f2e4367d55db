"""Law-state files of the compensator: a strict reader and an atomic writer (ROS-free).

A state file holds what a compensator law learned (``nnref.core.laws.base.Law.state``): one
JSON object with a string ``"format"`` key; what else it holds is the law's (a network's
weights, ``nnref.core.network``; a learned feedforward table, ...), validated by the law's
``load_state``. Saved at exit, loaded for a warm start (``ReferenceCompensator.save_state``,
``load_state``).

Reading trusts nothing in the file: it must be a regular file (no device such as /dev/zero, no
FIFO, no directory) of at most ``MAX_FILE_BYTES``, checked with fstat on the opened file before
reading and again while reading (a bounded read); valid UTF-8 JSON without NaN/Infinity, nested
no deeper than Python's recursion limit, integers of at most ``MAX_INTEGER_DIGITS`` digits. Any
problem raises ``StateFileError`` with one line naming the file and the problem.

Writing is atomic: a temporary file in the target's directory is written, flushed and fsynced,
then renamed over the target (``os.replace``) and the directory fsynced. A failed write (a full
disk) removes the temporary file, leaves an existing target unchanged and raises the OSError.
"""

import json
import os
import stat
import tempfile

MAX_FILE_BYTES = 1 << 20
"""Largest state file read [bytes]; the largest network (256 hidden units) needs ~0.1 MB."""
MAX_INTEGER_DIGITS = 20
"""Longest integer literal accepted [digits] (a 400-digit integer is no learned number)."""


class StateFileError(ValueError):
    """A state file cannot be used; the message is one line naming the file and the problem."""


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
            raise StateFileError(f'cannot read the law state from {path}: not a regular file '
                                   '(a device, FIFO or directory)')
        if info.st_size > MAX_FILE_BYTES:
            raise StateFileError(f'cannot read the law state from {path}: {info.st_size} bytes, '
                                   f'more than the {MAX_FILE_BYTES} bytes a state file has')
        chunks, size = [], 0
        while size <= MAX_FILE_BYTES:
            chunk = os.read(fd, MAX_FILE_BYTES + 1 - size)
            if not chunk:
                break
            chunks.append(chunk)
            size += len(chunk)
        if size > MAX_FILE_BYTES:
            raise StateFileError(f'cannot read the law state from {path}: it grew beyond '
                                   f'{MAX_FILE_BYTES} bytes while being read')
        return b''.join(chunks)
    finally:
        os.close(fd)


def read_state(path):
    """Return the JSON object of a law-state file (a dict with a string 'format').

    Raises StateFileError (a ValueError) with one line for anything else (see the module
    docstring for the checks); what the object holds is the law's to validate
    (``Law.load_state``).
    """
    path = os.fspath(path)
    try:
        raw = _read_bounded(path)
    except OSError as error:
        raise StateFileError(f'cannot read the law state from {path}: '
                             f'{error.strerror or error}') from None
    try:
        data = json.loads(raw.decode('utf-8'), parse_constant=_reject_constant,
                          parse_int=_parse_int)
    except UnicodeDecodeError:
        raise StateFileError(f'cannot read the law state from {path}: not UTF-8 text') from None
    except RecursionError:
        raise StateFileError(f'cannot read the law state from {path}: JSON nested far deeper '
                             'than a state file') from None
    except ValueError as error:
        raise StateFileError(f'cannot read the law state from {path}: {error}') from None
    if not isinstance(data, dict) or not isinstance(data.get('format'), str):
        raise StateFileError(f'law state in {path}: expected a JSON object with a "format" '
                             'string')
    return data


def _new_file_mode():
    # The mode open() would give a new file: 0o666 less the umask (read by setting it back).
    umask = os.umask(0o022)
    os.umask(umask)
    return 0o666 & ~umask


def write_state(path, state):
    """Write the law state ``state`` (a JSON object) to ``path`` atomically.

    The target is replaced only by a complete, fsynced file; on any failure (OSError, e.g.
    ENOSPC, or ValueError for a non-finite number) the temporary file is removed, an existing
    target is left as it was, and the error is raised.
    """
    path = os.path.abspath(os.fspath(path))
    text = json.dumps(state, indent=1, allow_nan=False) + '\n'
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
