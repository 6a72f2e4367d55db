"""The analyze command in-process: table, JSON, figures, truncation and bad input."""

import json

from conftest import DT, step_response, write_run
from mcap.records import Chunk, Footer, Message
from mcap.stream_reader import breakup_chunk, StreamReader
import numpy as np
import pytest

from nnref.analysis.cli import main
from nnref.analysis.reader import read_bag


def _run(capsys, argv):
    code = main(argv)
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def _fails(capsys, argv):
    with pytest.raises(SystemExit) as exit_info:
        main(argv)
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert exit_info.value.code != 0
    assert len(lines) == 1, captured.err
    assert 'Traceback' not in captured.err
    return lines[0]


def test_table_and_json(capsys, step_bag, tmp_path):
    """Two bags side by side and as JSON."""
    other = tmp_path / 'other.mcap'
    t = np.arange(0, 401) * DT
    write_run(other, t, step_response(t, zeta=0.7))
    code, out, err = _run(capsys, [str(step_bag), str(other), '--label', 'uncertain',
                                   '--label', 'compensated'])
    assert code == 0 and err == ''
    header = out.splitlines()[0].split()
    assert header == ['metric', 'uncertain', 'compensated']
    assert 'overshoot [%]' in out and 'never' not in out.split('settled ±5 %')[1][:40]
    code, out, _ = _run(capsys, ['--json', str(step_bag), str(other)])
    data = json.loads(out)
    assert [bag['label'] for bag in data['bags']] == ['step', 'other']
    first, second = (bag['metrics'] for bag in data['bags'])
    assert first['overshoot_percent'] == pytest.approx(37.23, abs=0.3)
    assert second['overshoot_percent'] == pytest.approx(
        100 * np.exp(-0.7 * np.pi / np.sqrt(1 - 0.49)), abs=0.3)
    assert second['y_rms_error'] is None and second['phi_f_range'] is None
    assert first['phi_p_range'][0] == pytest.approx(-0.02)


def test_figures(capsys, step_bag, tmp_path):
    """The five figures are written as PNG with several runs overlaid."""
    outdir = tmp_path / 'figures'
    code, out, _ = _run(capsys, [str(step_bag), str(step_bag), '--label', 'nominal',
                                 '--label', 'compensated', '--figures', str(outdir)])
    assert code == 0
    names = sorted(p.name for p in outdir.iterdir())
    assert names == ['force_tracking.png', 'nn_correction_force.png',
                     'nn_correction_position.png', 'x_position.png', 'y_tracking.png']
    for path in outdir.iterdir():
        data = path.read_bytes()
        assert data[:8] == b'\x89PNG\r\n\x1a\n' and len(data) > 10_000


def _messages_in_chunks_before(path, cut):
    """Count messages in the chunks of a complete file that end before byte cut."""
    with open(path, 'rb') as stream:
        reader = StreamReader(stream, emit_chunks=True)
        count = 0
        for record in reader.records:
            if isinstance(record, Chunk) and stream.tell() <= cut:
                count += sum(isinstance(r, Message) for r in breakup_chunk(record))
            if isinstance(record, Footer):
                break
    return count


def test_truncated_bag_is_recovered(capsys, tmp_path):
    """A finished bag cut in the middle: complete chunks are read, the cut is reported."""
    t = np.arange(0, 801) * DT
    full = tmp_path / 'full.mcap'
    write_run(full, t, step_response(t), chunk_size=4096)
    data = full.read_bytes()
    cut = len(data) // 2
    truncated = tmp_path / 'cut.mcap'
    truncated.write_bytes(data[:cut])
    bag = read_bag(truncated)
    expected = _messages_in_chunks_before(full, cut)
    assert 0 < bag.recovered == expected < 2 * len(t)
    assert bag.truncated
    assert bag.truncation_note().startswith(f'truncated: recovered {expected} messages up to t=')
    wrenches = bag.messages['/ft_sensor/wrench']
    assert [m.wrench.force.x for _, m in wrenches] == pytest.approx(
        step_response(t)[:len(wrenches)])
    assert not read_bag(full).truncated
    code, out, err = _run(capsys, [str(truncated)])
    assert code == 0
    assert f'truncated: recovered {expected} messages up to t=' in err
    assert 'truncated' in out


def test_unfinished_writer_is_recovered(tmp_path):
    """A file whose writer never finished (as after SIGKILL) after flush()."""
    t = np.arange(0, 100) * DT
    path = tmp_path / 'killed.mcap'
    writer = write_run(path, t, step_response(t), finish=False)
    writer.flush()
    bag = read_bag(path)
    assert bag.truncated and bag.recovered == 2 * len(t)
    assert bag.last_log_time_ns == pytest.approx(t[-1] * 1e9)
    writer.finish()


def test_bad_input(capsys, tmp_path):
    """Missing file, not MCAP, empty file, missing topics, label count: one line, exit 1."""
    missing = tmp_path / 'missing.mcap'
    assert _fails(capsys, [str(missing)]) == f'analyze: error: {missing}: no such file'
    text = tmp_path / 'notes.mcap'
    text.write_text('hello\n')
    assert _fails(capsys, [str(text)]) == f'analyze: error: {text}: not an MCAP file'
    empty = tmp_path / 'empty.mcap'
    empty.write_bytes(b'')
    assert 'not an MCAP file' in _fails(capsys, [str(empty)])
    assert 'is a directory' in _fails(capsys, [str(tmp_path)])

    from nnref.bag.writer import BagWriter

    joints_only = tmp_path / 'joints.mcap'
    with BagWriter(str(joints_only)) as writer:
        writer.write_object('/joint_states', 'sensor_msgs/msg/JointState', {
            'header': {'stamp': {'sec': 0, 'nanosec': 0}, 'frame_id': ''},
            'name': ['joint1', 'joint2'], 'position': [0.1, 0.2], 'velocity': [],
            'effort': []})
    line = _fails(capsys, [str(joints_only)])
    assert str(joints_only) in line and '/ft_sensor/wrench' in line
    no_target = tmp_path / 'no_target.mcap'
    t = np.arange(0, 50) * DT
    write_run(no_target, t, step_response(t), include_target=False)
    line = _fails(capsys, [str(no_target)])
    assert '/controller/target_wrench' in line and 'desired force' in line
    code, out, _ = _run(capsys, [str(no_target), '--desired-force', '20'])
    assert code == 0
    line = _fails(capsys, [str(no_target), '--label', 'a', '--label', 'b'])
    assert 'label' in line
