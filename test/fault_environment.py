"""What some fault tests need from the machine: a tmpfs or an ext4 image they mount, a
network namespace.

They need root (CAP_SYS_ADMIN, CAP_NET_ADMIN).  Where the machine refuses, the test is
skipped with a reason starting with SKIP_PREFIX, so that a run's summary (pytest -ra)
shows it and a list of allowed skips can match it.
"""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

SKIP_PREFIX = 'fault environment unavailable:'


def skip(reason: str):
    pytest.skip(f'{SKIP_PREFIX} {reason}')


def run(argv, check=True) -> subprocess.CompletedProcess:
    return subprocess.run(argv, capture_output=True, text=True, timeout=60, check=check)


class Tmpfs:
    """A tmpfs of `size` mounted at `path` (a small disk that fills, or goes read-only)."""

    def __init__(self, path: Path, size: str):
        self.path = Path(path)
        self.path.mkdir(parents=True, exist_ok=True)
        if shutil.which('mount') is None:
            skip('no mount command')
        done = run(['mount', '-t', 'tmpfs', '-o', f'size={size},mode=0755', 'tmpfs',
                    str(self.path)], check=False)  # fmt: skip
        if done.returncode != 0:
            skip(f'cannot mount a tmpfs ({done.stderr.strip() or done.returncode})')

    def read_only(self) -> None:
        run(['mount', '-o', 'remount,ro', str(self.path)])

    def unmount(self) -> None:
        run(['umount', '-l', str(self.path)], check=False)


class Ext4Image:
    """A small ext4 file system on a loop device, mounted `errors=remount-ro`.

    `fail()` raises an ext4 error (sysfs `trigger_fs_error`), as a failing disk does: the
    kernel makes the file system read-only at once, with files still open for writing.
    """

    def __init__(self, path: Path, size_mb: int = 32):
        self.path = Path(path)
        self.image = self.path.with_name(self.path.name + '.img')
        for tool in ('mkfs.ext4', 'mount', 'findmnt'):
            if shutil.which(tool) is None:
                skip(f'no {tool} command')
        with open(self.image, 'wb') as f:
            f.truncate(size_mb << 20)
        run(['mkfs.ext4', '-q', '-F', str(self.image)])
        self.path.mkdir(parents=True, exist_ok=True)
        done = run(['mount', '-o', 'loop,errors=remount-ro', str(self.image), str(self.path)],
                   check=False)  # fmt: skip
        if done.returncode != 0:
            skip(f'cannot mount an ext4 image ({done.stderr.strip() or done.returncode})')
        device = run(['findmnt', '-n', '-o', 'SOURCE', str(self.path)]).stdout.strip()
        self.trigger = Path('/sys/fs/ext4') / Path(device).name / 'trigger_fs_error'
        if not self.trigger.exists():
            self.unmount()
            skip(f'cannot make an ext4 image fail: the kernel has no {self.trigger}')

    def fail(self) -> None:
        self.trigger.write_text('ac_adcbc test: the disk fails\n')

    def unmount(self) -> None:
        run(['umount', str(self.path)], check=False)
        if self.path.is_mount():
            run(['umount', '-l', str(self.path)], check=False)
        self.image.unlink(missing_ok=True)


class NetNamespace:
    """A network namespace with only its loopback, for loss on loopback (`tc … netem`).

    Its processes run through `ip netns exec`; Fast DDS is forced onto UDP there
    (FASTDDS_BUILTIN_TRANSPORTS=UDPv4), since shared memory would bypass the loss.
    Nothing leaves the namespace: it has no interface but `lo`.
    """

    _count = 0

    def __init__(self):
        import os

        for tool in ('ip', 'tc'):
            if shutil.which(tool) is None:
                skip(f'no {tool} command (iproute2; scripts/setup.sh installs it)')
        NetNamespace._count += 1
        self.name = f'ac_test_{os.getpid()}_{NetNamespace._count}'
        done = run(['ip', 'netns', 'add', self.name], check=False)
        if done.returncode != 0:
            skip(f'cannot create a network namespace ({done.stderr.strip() or done.returncode})')
        self.created = True
        run(self.prefix() + ['ip', 'link', 'set', 'lo', 'up'])
        run(self.prefix() + ['ip', 'link', 'set', 'lo', 'multicast', 'on'], check=False)
        self.lossy = None  # how packets are being dropped: 'netem', 'lo down', or None

    def prefix(self):
        return ['ip', 'netns', 'exec', self.name]

    def environment(self, env):
        """`env` for a process of the namespace: Fast DDS on UDP over the namespace's `lo`.

        With ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, rmw_fastrtps sets the participant's
        transports itself (shared memory and UDP on 127.0.0.1), whatever
        FASTDDS_BUILTIN_TRANSPORTS says, and shared memory would carry the data past the
        loss.  So the range is SUBNET here, with 127.0.0.1 as the static peer: in a
        namespace whose only interface is `lo`, the subnet is the loopback, and no packet
        can leave it.
        """
        return dict(
            env,
            FASTDDS_BUILTIN_TRANSPORTS='UDPv4',
            ROS_AUTOMATIC_DISCOVERY_RANGE='SUBNET',
            ROS_STATIC_PEERS='127.0.0.1',
        )

    def lose_everything(self) -> None:
        """Drop every packet on the namespace's loopback until `restore()`.

        With `tc … netem loss 100%` where the kernel has netem (sch_netem); otherwise by
        taking `lo` down, which drops every packet sent on it just as silently (sendto
        succeeds, nothing arrives) and, brought up again, carries them as before.
        """
        done = run(self.prefix() + ['tc', 'qdisc', 'add', 'dev', 'lo', 'root', 'netem', 'loss',
                                    '100%'], check=False)  # fmt: skip
        if done.returncode == 0:
            self.lossy = 'netem'
        else:
            run(self.prefix() + ['ip', 'link', 'set', 'lo', 'down'])
            self.lossy = 'lo down'

    def restore(self) -> None:
        if self.lossy == 'netem':
            run(self.prefix() + ['tc', 'qdisc', 'del', 'dev', 'lo', 'root'], check=False)
        elif self.lossy == 'lo down':
            run(self.prefix() + ['ip', 'link', 'set', 'lo', 'up'], check=False)
        self.lossy = None

    def delete(self) -> None:
        self.restore()
        run(['ip', 'netns', 'del', self.name], check=False)
