"""Law-state files: the strict reader and atomic writer (nnref.core.state_files, issue 16).

Exercised with the default law's state, its network's weights (format nnref-weights-1).
"""

import json
import os

import pytest

from nnref.core.compensator import CompensatorConfig, ReferenceCompensator
from nnref.core.state_files import MAX_FILE_BYTES, read_state, StateFileError, write_state

LAW = CompensatorConfig(method='network')  # a law whose state is a network's weights
NETWORK = ReferenceCompensator(LAW).network.config
N_IN, N_HIDDEN, N_OUT = NETWORK.inputs, NETWORK.hidden, NETWORK.outputs


def _saved(tmp_path):
    path = tmp_path / 'w.json'
    ReferenceCompensator(LAW).save_state(path)
    return path, json.loads(path.read_text())


def _with(data, **changes):
    return json.dumps(dict(data, **changes))


def _bad_files(data):
    w1, w2 = data['w1'], data['w2']
    big = '9' * 400
    return {
        'deeply nested': ('[' * 100_000 + ']' * 100_000, 'nested far deeper'),
        '400-digit integer': (json.dumps(data).replace(repr(w1[0][0]), big, 1),
                              'an integer of 400 digits'),
        'digit strings': (_with(data, w1=[[str(x) for x in row] for row in w1]),
                          'is not a number'),
        'booleans': (_with(data, w2=[[True] * len(row) for row in w2]), 'is not a number'),
        'null': (_with(data, w2=[[None] * len(row) for row in w2]), 'is not a number'),
        'NaN literal': (json.dumps(data).replace(repr(w1[0][0]), 'NaN', 1),
                        'NaN is not a finite number'),
        'overflowing float': (json.dumps(data).replace(repr(w1[0][0]), '1e999', 1),
                              'is not finite'),
        'rows of lists': (_with(data, w1=[[[x] for x in row] for row in w1]),
                          'is not a number'),
        'wrong shape': (_with(data, w1=w1[:-1]), f"'w1' must be a list of {N_HIDDEN} rows"),
        'short row': (_with(data, w2=[row[:-1] for row in w2]),
                      f'must be a list of {N_HIDDEN + 1} numbers'),
        'other network': (_with(data, hidden=N_HIDDEN + 2),
                          f'are for a {N_IN}-{N_HIDDEN + 2}-{N_OUT} network'),
        'hidden as string': (_with(data, hidden=str(N_HIDDEN)),
                             f'are for a {N_IN}-{N_HIDDEN}-{N_OUT} network'),
        'unknown key': (_with(data, extra=1), 'has unknown keys extra'),
        'missing key': (json.dumps({k: v for k, v in data.items() if k != 'w2'}), 'lacks w2'),
        'other format': (_with(data, format='nnref-weights-0'), "format 'nnref-weights-0'"),
        'not an object': ('[1, 2, 3]', 'expected a JSON object'),
        'broken JSON': ('{"w1": [', 'cannot read the law state'),
        'not UTF-8': (b'{"w1": "\xff"}', 'not UTF-8'),
    }


CASES = sorted(_bad_files({'w1': [[0.5]], 'w2': [[0.5]]}))  # the names only


@pytest.mark.parametrize('case', CASES)
def test_bad_weight_files_are_refused_with_one_line(tmp_path, case):
    """Each malformed file raises StateFileError with one line; the weights stay as they were."""
    _, data = _saved(tmp_path)
    content, expected = _bad_files(data)[case]
    bad = tmp_path / 'bad.json'
    if isinstance(content, bytes):
        bad.write_bytes(content)
    else:
        bad.write_text(content)
    comp = ReferenceCompensator(LAW)
    before = comp.network.weights()
    with pytest.raises(StateFileError) as error:
        comp.load_state(bad)
    message = str(error.value)
    assert expected in message and str(bad) in message
    assert '\n' not in message
    assert comp.network.weights() == before


def test_devices_fifos_directories_and_big_files_are_not_read(tmp_path):
    """Devices, FIFOs, directories and files above the size limit are refused unread.

    /dev/zero and a FIFO without a writer would read without bound or block.
    """
    fifo = tmp_path / 'fifo'
    os.mkfifo(fifo)
    for path in ('/dev/zero', '/dev/urandom', fifo, tmp_path):
        with pytest.raises(StateFileError, match='not a regular file'):
            read_state(path)
    big = tmp_path / 'big.json'
    with open(big, 'wb') as f:
        f.truncate(MAX_FILE_BYTES + 1)  # sparse: no data written
    with pytest.raises(StateFileError, match=f'{MAX_FILE_BYTES + 1} bytes, more than'):
        read_state(big)
    with pytest.raises(StateFileError, match='No such file'):
        read_state(tmp_path / 'missing.json')


def test_weights_above_the_norm_bound_are_refused_before_use(tmp_path):
    """Finite but absurd magnitudes: refused by the envelope's weight-norm bound, unchanged."""
    path, data = _saved(tmp_path)
    path.write_text(_with(data, w1=[[1e300] * len(row) for row in data['w1']]))
    comp = ReferenceCompensator(LAW)
    before = comp.network.weights()
    with pytest.raises(ValueError, match='exceeds the health bound'):
        comp.load_state(path)
    assert comp.network.weights() == before


def test_integers_are_numbers(tmp_path):
    """JSON integers of normal length are weights (0 is a weight written as 0)."""
    path, data = _saved(tmp_path)
    w1 = [[0] + row[1:] for row in data['w1']]
    path.write_text(_with(data, w1=w1))
    comp = ReferenceCompensator(LAW)
    comp.load_state(path)
    read_w1 = comp.network.weights()[0]
    assert read_w1[0][0] == 0.0 and type(read_w1[0][0]) is float


def test_atomic_save_replaces_and_keeps_the_mode(tmp_path):
    """A save writes a complete file under the target's name, keeps its mode, no temp left."""
    path, _ = _saved(tmp_path)
    os.chmod(path, 0o640)
    trained = ReferenceCompensator(LAW)
    weights = ([[0.25] * (N_IN + 1)] * N_HIDDEN, [[-0.5] * (N_HIDDEN + 1)] * N_OUT)
    trained.network.set_weights(*weights)
    trained.save_state(path)
    assert os.stat(path).st_mode & 0o777 == 0o640
    saved = read_state(path)
    assert (saved['w1'], saved['w2']) == tuple(map(list, weights))
    assert sorted(p.name for p in tmp_path.iterdir()) == ['w.json']


def test_save_on_a_full_disk_raises_and_keeps_the_previous_file(small_disk):
    """ENOSPC: OSError raised, the existing weights file unchanged, no temporary file left."""
    disk = small_disk(64)
    target = disk / 'w.json'
    ReferenceCompensator(LAW).save_state(target)
    before = target.read_bytes()
    small_disk.fill(disk)
    comp = ReferenceCompensator(LAW)
    comp.network.set_weights([[0.125] * (N_IN + 1)] * N_HIDDEN, [[0.0] * (N_HIDDEN + 1)] * N_OUT)
    with pytest.raises(OSError) as error:
        comp.save_state(target)
    assert error.value.errno == 28  # ENOSPC
    assert target.read_bytes() == before
    assert sorted(p.name for p in disk.iterdir()) == ['filler', 'w.json']
    new = disk / 'new.json'
    with pytest.raises(OSError):
        write_state(new, comp.network.state())
    assert not new.exists()  # no 0-byte file

