"""Two "hosts" on one Linux machine: network namespaces joined by a veth pair (no ROS).

Used by the two-host test (tests/reliability/test_two_hosts.py) and the bench's two-host
stage (``nnref.bench.twohost``): host A and host B are network namespaces, each with its own
loopback and one interface ``eth0`` (10.231.0.1/24 and 10.231.0.2/24), the two ends of one
veth pair. Every process started with ``Host.command`` also gets a private, empty
``/dev/shm`` (a tmpfs in its own mount namespace), so nothing but that link joins the hosts:
no shared loopback, no shared memory transport. Needs root (CAP_SYS_ADMIN, CAP_NET_ADMIN),
``ip`` (iproute2) and ``unshare`` (util-linux).

Names carry the creating process id (``nnref-<pid>-<n>-a``), so parallel runs never collide
and ``TwoHosts.up`` removes the namespaces of runs whose process is gone (a killed test run).
"""

from dataclasses import dataclass
import json
import os
import re
import shutil
import signal
import subprocess
import time

INTERFACE = 'eth0'
SUBNET = '10.231.0'
PREFIX = 24
NAME = re.compile(r'^nnref-(\d+)-\d+-[ab]$')
# The command every process of a host runs under: its own mount namespace with an empty
# tmpfs on /dev/shm (Fast DDS's shared-memory transport cannot reach across), then exec.
PRIVATE_SHM = ('mount -t tmpfs -o size=256m,mode=1777 nnref-shm /dev/shm '
               '&& exec "$@"')


class HostsError(RuntimeError):
    """Setting the namespaces up or down failed (the message says which command)."""


def _ip(*args, check=True):
    done = subprocess.run(['ip', *args], stdin=subprocess.DEVNULL, capture_output=True,
                          text=True, timeout=30)
    if check and done.returncode != 0:
        raise HostsError(f"'ip {' '.join(args)}' failed: {done.stderr.strip()}")
    return done


def unavailable():
    """Return why two hosts cannot be made here (a line), or None when they can."""
    if os.geteuid() != 0:
        return 'needs root to create network namespaces (ip netns, veth)'
    for tool in ('ip', 'unshare', 'mount'):
        if shutil.which(tool) is None:
            return f"needs '{tool}' on PATH"
    probe = f'nnref-{os.getpid()}-probe'
    done = _ip('netns', 'add', probe, check=False)
    if done.returncode != 0:
        return f'cannot create a network namespace: {done.stderr.strip()}'
    _ip('netns', 'del', probe, check=False)
    return None


def ros_environment(domain_id, discovery, peer=None):
    """Return the ROS 2 environment of a node that talks to other hosts.

    discovery: 'subnet' (multicast discovery on the link: ROS_AUTOMATIC_DISCOVERY_RANGE=
    SUBNET) or 'static' (no multicast: LOCALHOST range plus ROS_STATIC_PEERS = ``peer``, the
    other host). Fast DDS is restricted to UDPv4 (FASTDDS_BUILTIN_TRANSPORTS), as between
    containers: no shared-memory transport is even tried.
    """
    env = {'ROS_DOMAIN_ID': str(domain_id), 'FASTDDS_BUILTIN_TRANSPORTS': 'UDPv4'}
    if discovery == 'subnet':
        env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'SUBNET'
    elif discovery == 'static':
        env.update(ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', ROS_STATIC_PEERS=peer)
    else:
        raise ValueError(f"discovery must be 'subnet' or 'static', got {discovery!r}")
    return env


@dataclass(frozen=True)
class Host:
    """One host: its network namespace, its address on the link, the other host's address.

    namespace: the ``ip netns`` name; address, peer: IPv4 addresses (dotted) of this host's
    and the other host's ``eth0``.
    """

    name: str
    namespace: str
    address: str
    peer: str

    def command(self, args):
        """Return ``args`` wrapped to run on this host (its netns, a private /dev/shm)."""
        return ['ip', 'netns', 'exec', self.namespace, 'unshare', '--mount',
                '--propagation', 'private', '--', 'sh', '-c', PRIVATE_SHM, 'nnref-host',
                *args]

    def ros_environment(self, domain_id, discovery):
        """Return the ROS 2 environment of a node on this host talking to the other one.

        See ``ros_environment`` (the other host is the static peer).
        """
        return ros_environment(domain_id, discovery, self.peer)

    def environment(self, domain_id, discovery, base=None):
        """Return ``base`` (default os.environ) with this host's ROS settings.

        Any ROS_STATIC_PEERS of ``base`` is dropped unless ``discovery`` sets it.
        """
        env = dict(os.environ if base is None else base)
        env.pop('ROS_STATIC_PEERS', None)
        env.update(self.ros_environment(domain_id, discovery))
        return env

    def counters(self):
        """Return this host's link counters: eth0 bytes/packets, IP multicast in/out.

        Keys: tx_bytes, rx_bytes, tx_packets, rx_packets (the interface), in_mcast_packets,
        out_mcast_packets (IpExt of the namespace's /proc/net/netstat).
        """
        link = json.loads(_ip('-n', self.namespace, '-j', '-s', 'link', 'show', 'dev',
                              INTERFACE).stdout)[0]['stats64']
        out = {'tx_bytes': link['tx']['bytes'], 'rx_bytes': link['rx']['bytes'],
               'tx_packets': link['tx']['packets'], 'rx_packets': link['rx']['packets']}
        netstat = subprocess.run(['ip', 'netns', 'exec', self.namespace, 'cat',
                                  '/proc/net/netstat'], capture_output=True, text=True,
                                 check=True, timeout=30).stdout.splitlines()
        names, values = [line.split()[1:] for line in netstat if line.startswith('IpExt:')]
        ipext = dict(zip(names, (int(v) for v in values)))
        out['in_mcast_packets'] = ipext['InMcastPkts']
        out['out_mcast_packets'] = ipext['OutMcastPkts']
        return out

    def pids(self):
        """Return the ids of the processes running in this host's network namespace."""
        done = _ip('netns', 'pids', self.namespace, check=False)
        return [int(p) for p in done.stdout.split()]

    def nodes(self):
        """Return {pid: executable} of the nnref nodes running on this host."""
        found = {}
        for pid in self.pids():
            try:
                with open(f'/proc/{pid}/cmdline', 'rb') as f:
                    args = f.read().split(b'\0')
            except OSError:
                continue  # gone meanwhile
            name = next((a.rsplit(b'/', 1)[1].decode() for a in args if b'/lib/nnref/' in a),
                        None)
            if name is not None:
                found[pid] = name
        return found

    def link(self, up):
        """Set this host's end of the link up (True) or down (False)."""
        _ip('-n', self.namespace, 'link', 'set', 'dev', INTERFACE, 'up' if up else 'down')


class TwoHosts:
    """Hosts A and B joined by one veth pair; ``with TwoHosts() as hosts:`` cleans up.

    ``down()`` kills whatever still runs in the namespaces and deletes them (and with them
    the veth pair); it is safe to call more than once.
    """

    _made = 0

    def __init__(self):
        """Choose unique names (nothing is created before ``up``)."""
        TwoHosts._made += 1
        tag = f'nnref-{os.getpid()}-{TwoHosts._made}'
        self.a = Host('A', f'{tag}-a', f'{SUBNET}.1', f'{SUBNET}.2')
        self.b = Host('B', f'{tag}-b', f'{SUBNET}.2', f'{SUBNET}.1')
        self._up = False

    def up(self):
        """Create both namespaces, the link and the addresses; bring everything up."""
        sweep_stale()
        try:
            for host in (self.a, self.b):
                _ip('netns', 'add', host.namespace)
                self._up = True
            # Both ends are created inside their namespaces: never visible on this machine.
            _ip('link', 'add', INTERFACE, 'netns', self.a.namespace, 'type', 'veth', 'peer',
                'name', INTERFACE, 'netns', self.b.namespace)
            for host in (self.a, self.b):
                ns = host.namespace
                _ip('-n', ns, 'addr', 'add', f'{host.address}/{PREFIX}', 'dev', INTERFACE)
                _ip('-n', ns, 'link', 'set', 'dev', 'lo', 'up')
                _ip('-n', ns, 'link', 'set', 'dev', INTERFACE, 'up')
        except BaseException:
            self.down()
            raise
        return self

    def down(self):
        """Kill the processes left in the namespaces, then delete the namespaces."""
        if not self._up:
            return
        for host in (self.a, self.b):
            _remove(host.namespace)
        self._up = False

    def __enter__(self):
        """Set the hosts up."""
        return self.up()

    def __exit__(self, *exc):
        """Tear the hosts down."""
        self.down()


def _remove(namespace):
    for sig in (signal.SIGTERM, signal.SIGKILL):
        pids = [int(p) for p in _ip('netns', 'pids', namespace, check=False).stdout.split()]
        for pid in pids:
            try:
                os.kill(pid, sig)
            except ProcessLookupError:
                pass
        deadline = time.monotonic() + 5.0
        while pids and time.monotonic() < deadline:
            pids = [p for p in pids if _running(p)]
            time.sleep(0.05)
        if not pids:
            break
    _ip('netns', 'del', namespace, check=False)


def _running(pid):
    """Return True while process ``pid`` exists and is not a zombie."""
    try:
        with open(f'/proc/{pid}/stat', encoding='ascii', errors='replace') as f:
            return f.read().rsplit(')', 1)[1].split()[0] != 'Z'
    except (OSError, IndexError):
        return False


def sweep_stale():
    """Delete the namespaces this module made for processes that no longer exist."""
    listed = _ip('netns', 'list', check=False).stdout.split('\n')
    for line in listed:
        name = line.split(' ', 1)[0]
        m = NAME.match(name)
        if m and not _running(int(m.group(1))):
            _remove(name)
