"""A full disk with the logs on it (issue 24): the recorder's bag write fails with ENOSPC and
its log cannot take a line either (stdout and stderr on /dev/full). Its exit must still read
"disk full", as the run quotes it (``Child.cause``, the reason of
:func:`tether_hil.rig.run.died`), not "crashed: File ..." with status 1."""
from __future__ import annotations

import sys

from tether_hil.bag import read_bag
from tether_hil.rig.run import died
from tether_hil.rig.supervisor import Supervisor
from tether_rig.process import EXIT_DISK_FULL

EXIT_TIMEOUT_S = 60.0  # start-up and the first flush on a loaded machine

FULL_DISK = '''
import errno, os
from tether_hil.bag import writer
def full(self):
    raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
writer.BagWriter.flush_if_due = full  # the recorder's timer writes through it
out = os.open('/dev/full', os.O_WRONLY)  # the log is on the full disk too
os.dup2(out, 1)
os.dup2(out, 2)
from tether_hil.rig.recorder import main
main(['--ros-args', '-p', 'bag_path:={bag}'])
'''


def test_a_full_disk_under_the_log_too_reads_disk_full(tmp_path):
    bag = tmp_path / 'bag'
    with Supervisor(tmp_path / 'logs', grace_s=EXIT_TIMEOUT_S) as sup:
        recorder = sup.start('recorder', [sys.executable, '-c', FULL_DISK.format(bag=bag)],
                             node=True)
        assert recorder.wait(EXIT_TIMEOUT_S) == EXIT_DISK_FULL, recorder.output()
        reason = died(recorder)
    assert reason.startswith(f'recorder exited early with status {EXIT_DISK_FULL}: disk full '
                             '(EFBIG/ENOSPC)'), reason
    assert read_bag(bag).messages == []  # finalised all the same (its close did not fail)
