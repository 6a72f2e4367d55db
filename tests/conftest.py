"""Shared pytest fixtures: DDS isolation and in-process ROS contexts."""

import os

# Isolate every test process from other ROS graphs on the machine before rclpy starts DDS.
os.environ.setdefault('ROS_DOMAIN_ID', str(1 + os.getpid() % 100))
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.pop('ROS_STATIC_PEERS', None)

import pytest  # noqa: E402


@pytest.fixture
def ros_context():
    """Yield a fresh, initialized rclpy Context and shut it down afterwards."""
    import rclpy
    from rclpy.context import Context

    context = Context()
    rclpy.init(context=context, domain_id=int(os.environ['ROS_DOMAIN_ID']))
    try:
        yield context
    finally:
        rclpy.try_shutdown(context=context)


@pytest.fixture
def events_executor(ros_context):
    """Yield an EventsExecutor bound to the test's context, shut down afterwards."""
    from rclpy.experimental import EventsExecutor

    executor = EventsExecutor(context=ros_context)
    try:
        yield executor
    finally:
        executor.shutdown()


class SmallDisks:
    """Small tmpfs file systems for full-disk tests, each unmounted by ``close()``."""

    def __init__(self, directory):
        """Mount under ``directory``."""
        self.directory = directory
        self.mounts = []

    def __call__(self, kib):
        """Mount a tmpfs of ``kib`` KiB and return its path; skip where mounting is refused."""
        import subprocess

        path = self.directory / f'disk{len(self.mounts)}'
        path.mkdir()
        done = subprocess.run(['mount', '-t', 'tmpfs', '-o', f'size={kib}k', 'tmpfs', str(path)],
                              capture_output=True, text=True)
        if done.returncode != 0:
            pytest.skip(f'cannot mount a small tmpfs for a full disk (needs root or '
                        f'CAP_SYS_ADMIN): {done.stderr.strip()}')
        self.mounts.append(path)
        return path

    @staticmethod
    def fill(directory):
        """Fill the file system of ``directory`` with a file 'filler' until ENOSPC."""
        with open(directory / 'filler', 'wb', buffering=0) as f:
            try:
                while True:
                    f.write(b'\0' * 4096)
            except OSError:
                pass

    def bind(self, source, target):
        """Bind-mount the file ``source`` onto the file ``target`` (unmounted by close)."""
        import subprocess

        target.touch()
        subprocess.run(['mount', '--bind', str(source), str(target)], check=True)
        self.mounts.append(target)

    def close(self):
        """Unmount everything (lazily: a process still holding a file cannot block it)."""
        import subprocess

        for path in reversed(self.mounts):
            subprocess.run(['umount', '-l', str(path)], capture_output=True)
        self.mounts = []


@pytest.fixture
def small_disk(tmp_path):
    """Yield a SmallDisks factory: ``small_disk(64)`` is the path of a 64 KiB tmpfs."""
    disks = SmallDisks(tmp_path)
    try:
        yield disks
    finally:
        disks.close()
