"""Real-time scheduling thread by thread (maglev_msgs_py.node.rtsched): only the spin thread and
the DDS data threads go to SCHED_FIFO; the CPU wake-up latency request is held."""
import json
import os
import subprocess
import sys

import pytest

from maglev_msgs_py.node import rtsched

CHILD = r'''
import ctypes, json, os, threading
from maglev_msgs_py.node import rtsched

libc = ctypes.CDLL(None)
ready, done, tids = threading.Barrier(4), threading.Event(), {}

def worker(name):
    libc.prctl(15, name.encode(), 0, 0, 0)          # PR_SET_NAME: as Fast DDS names its threads
    tids[name] = threading.get_native_id()
    ready.wait()
    done.wait()

for name in ('dds.shm.17919', 'dds.ev.0', 'dds.asyn.0.0'):
    threading.Thread(target=worker, args=(name,), daemon=True).start()
ready.wait()
rep = rtsched.enter_realtime(int(os.environ['PRIO']))
fds = [os.readlink(f'/proc/{os.getpid()}/fd/{f}') for f in os.listdir(f'/proc/{os.getpid()}/fd')
       if os.path.islink(f'/proc/{os.getpid()}/fd/{f}')]
after = None
if os.environ.get('LEAVE'):
    rtsched.leave_realtime(rep)
    after = [rtsched.policy_of(threading.get_native_id())] + [rtsched.policy_of(t)
                                                              for t in tids.values()]
print(json.dumps({'error': rep.error, 'promoted': rep.promoted, 'after': after,
                  'main': rtsched.policy_of(threading.get_native_id()),
                  **{n: rtsched.policy_of(t) for n, t in tids.items()},
                  'pm_qos': str(rtsched.PM_QOS) in fds, 'summary': rep.summary()}))
done.set()
'''


@pytest.mark.parametrize('text, expected', [('', None), ('0', None), ('50', 50), (' 10 ', 10)])
def test_priority_from_the_environment(text, expected):
    assert rtsched.requested({rtsched.ENV: text}) == expected
    assert rtsched.requested({}) is None


@pytest.mark.parametrize('text, match', [('high', 'write an integer 1-99'),
                                         ('120', 'priorities are 1-99'),
                                         ('-1', 'priorities are 1-99')])
def test_a_bad_priority_names_the_variable_and_the_fix(text, match):
    with pytest.raises(rtsched.RealtimeConfigError, match=match) as err:
        rtsched.requested({rtsched.ENV: text})
    assert rtsched.ENV in str(err.value) and isinstance(err.value, ValueError)


@pytest.mark.skipif(not rtsched.permitted(), reason='needs SCHED_FIFO permission (root or '
                    'CAP_SYS_NICE)')
def test_only_the_spin_thread_and_the_dds_data_threads_go_realtime():
    out = subprocess.run([sys.executable, '-c', CHILD], capture_output=True, text=True,
                         env={**os.environ, 'PRIO': '7'}, timeout=60)
    assert out.returncode == 0, out.stderr
    got = json.loads(out.stdout)
    assert got['error'] == ''
    assert got['main'] == ['SCHED_FIFO', 7]
    assert got['dds.shm.17919'] == ['SCHED_FIFO', 7]         # delivers our data: promoted
    assert got['dds.ev.0'] == ['SCHED_FIFO', 7]              # takes the writers' locks
    assert got['dds.asyn.0.0'] == ['SCHED_OTHER', 0]         # discovery sender: normal
    assert sorted(got['promoted']) == ['dds.ev.0', 'dds.shm.17919']
    if rtsched.PM_QOS.exists():
        assert got['pm_qos'], got['summary']                 # the request is held open
        assert '0 us requested' in got['summary']


def test_without_the_device_the_wakeup_request_says_why(tmp_path):
    text = rtsched.hold_wakeup_latency(0, tmp_path / 'missing' / 'cpu_dma_latency')
    assert text.startswith('not requested') and 'No such file' in text


@pytest.mark.skipif(not rtsched.permitted(), reason='needs SCHED_FIFO permission (root or '
                    'CAP_SYS_NICE)')
def test_leaving_real_time_puts_every_promoted_thread_back():
    out = subprocess.run([sys.executable, '-c', CHILD], capture_output=True, text=True,
                         env={**os.environ, 'PRIO': '7', 'LEAVE': '1'}, timeout=60)
    assert out.returncode == 0, out.stderr
    got = json.loads(out.stdout)
    assert got['after'] == [['SCHED_OTHER', 0]] * 4
