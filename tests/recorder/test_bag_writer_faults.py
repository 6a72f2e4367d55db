"""BagWriter faults (issue 16): stamps before 1970 and failing writes (a full disk)."""

import os
import subprocess
import sys
import textwrap

import pytest

from nnref.analysis.reader import read_bag
from nnref.bag.writer import BagTimeError, BagWriteError, BagWriter

WRENCH = 'geometry_msgs/msg/WrenchStamped'


def _wrench(sec, nanosec=0, fx=0.0):
    zero = {'x': 0.0, 'y': 0.0, 'z': 0.0}
    return {'header': {'stamp': {'sec': sec, 'nanosec': nanosec}, 'frame_id': 'base_link'},
            'wrench': {'force': dict(zero, x=fx), 'torque': zero}}


def _stamps(bag, topic='/ft_sensor/wrench'):
    return [m.header.stamp.sec for _, m in bag.messages.get(topic, [])]


def _summary_start(path):
    """Return the summary start offset written in an MCAP file's footer."""
    import struct

    with open(path, 'rb') as stream:
        # The file ends: summary_start u64, summary_offset_start u64, summary_crc u32, magic.
        stream.seek(-(8 + 8 + 4 + 8), os.SEEK_END)
        return struct.unpack('<Q', stream.read(8))[0]


def test_time_before_1970_is_refused_and_the_bag_still_finishes(tmp_path):
    """A negative log time: BagTimeError, nothing written; the bag finishes with the rest."""
    path = tmp_path / 'stamps.mcap'
    with BagWriter(path) as writer:
        data = writer.write_object('/ft_sensor/wrench', WRENCH, _wrench(1))
        for bad in (-5_000_000_000, -1, 1 << 64):
            with pytest.raises(BagTimeError, match='outside MCAP'):
                writer.write('/ft_sensor/wrench', data, bad)
        with pytest.raises(BagTimeError):
            writer.write('/ft_sensor/wrench', data, 10, publish_time_ns=-10)
        # write_object logs a message stamped before 1970 with the wall clock: it is kept.
        writer.write_object('/ft_sensor/wrench', WRENCH, _wrench(-3, 5))
        writer.write_object('/ft_sensor/wrench', WRENCH, _wrench(2))
    bag = read_bag(path)
    assert not bag.truncated
    assert sorted(_stamps(bag)) == [-3, 1, 2]
    assert writer.counts == {'/ft_sensor/wrench': 3}


def test_full_disk_cuts_the_bag_back_to_its_last_complete_chunk(small_disk):
    """ENOSPC mid-recording: BagWriteError; the file is a clean prefix of what was written."""
    disk = small_disk(32)
    writer = BagWriter(disk / 'full.mcap', chunk_size=2048)
    written = 0
    with pytest.raises(BagWriteError) as error:
        for k in range(100_000):
            writer.write_object('/ft_sensor/wrench', WRENCH, _wrench(k, fx=k * 1.2345678))
            written += 1
    assert error.value.errno == 28 and 'No space left on device' in str(error.value)
    assert writer.finished
    writer.finish()  # a no-op now, no second error
    handed = sum(writer.counts.values())
    assert handed == written + 1  # the message whose write failed is counted as handed over
    bag = read_bag(disk / 'full.mcap')
    assert bag.truncated and bag.problem.startswith('EndOfFile')  # cut at a record boundary
    assert bag.recovered == handed - writer.lost
    assert _stamps(bag) == list(range(bag.recovered))  # nothing before the failure lost
    assert writer.lost <= 2048 // 64  # at most the open chunk


def test_failing_summary_keeps_every_message(tmp_path):
    """A write failure in finish() after the last chunk: every message stays readable.

    A child process limits its file size (RLIMIT_FSIZE) to a few bytes past the data section
    of the same bag written without limit, so exactly the summary write fails.
    """
    script = textwrap.dedent("""
        import resource, signal, sys
        from nnref.bag.writer import BagWriteError, BagWriter
        path, limit = sys.argv[1], int(sys.argv[2])
        if limit:
            signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
            resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
        zero = {'x': 0.0, 'y': 0.0, 'z': 0.0}
        writer = BagWriter(path)
        for k in range(500):
            writer.write_object('/ft_sensor/wrench', 'geometry_msgs/msg/WrenchStamped', {
                'header': {'stamp': {'sec': k, 'nanosec': 0}, 'frame_id': 'base_link'},
                'wrench': {'force': dict(zero, x=float(k)), 'torque': zero}})
        try:
            writer.finish()
        except BagWriteError as error:
            print(error)
            sys.exit(3)
    """)

    def run(path, limit):
        return subprocess.run([sys.executable, '-c', script, str(path), str(limit)],
                              capture_output=True, text=True, timeout=60)

    full = tmp_path / 'full.mcap'
    assert run(full, 0).returncode == 0
    summary_start = _summary_start(full)
    limited = tmp_path / 'limited.mcap'
    done = run(limited, summary_start + 10)
    assert done.returncode == 3, done.stderr
    assert '0 messages of the open chunk lost' in done.stdout
    assert os.path.getsize(limited) == summary_start
    bag = read_bag(limited)
    assert bag.truncated and bag.recovered == 500
    assert _stamps(bag) == list(range(500))

