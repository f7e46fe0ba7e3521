"""Who is already on a run's topics? (`python -m maglev_tools.run.occupied NAMESPACE`), and
the one-run-per-domain lock.

`maglev run` asks this before it starts anything, in a child process with the nodes' own
environment (domain, discovery range), so the answer is the DDS graph the nodes would
join, whatever the caller's environment says. Any node in the run's namespace, or any
publisher or subscriber on one of its rig topics, means another graph (a run killed
without its nodes, a launch, a node started by hand) would exchange samples with ours.
Prints one JSON object: ``domain`` (the ROS domain id the nodes get, as rcl reads
ROS_DOMAIN_ID: "0x2a", "052" and " 42" are all 42) and ``found`` (``"node: why"``
strings); exit code 0 either way.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

from maglev_msgs_py.node.pinning import UNKNOWN_NODE  # an endpoint whose node is not named yet

WAIT_S = 1.5           # discovery of the participants already there (Fast DDS, localhost):
                       # 0.3-0.5 s here with maglev_msgs_py.discovery's profile; with Fast
                       # DDS's defaults 1.5 s missed a node once on a busy machine (2.5 s then)


class OccupiedError(ValueError):
    """Another graph is, or may be, on this run's domain and namespace."""


def occupants(namespace: str, wait_s: float = WAIT_S) -> tuple[int, list[str]]:
    """(domain id, nodes in ``namespace`` and endpoints on its rig topics), polled for up
    to ``wait_s`` (returns soon after any is seen)."""
    import rclpy
    from rclpy.node import Node

    from maglev_msgs_py import contract as c
    rclpy.init(args=['--ros-args', '--disable-rosout-logs'])
    node = Node('_maglev_occupancy_check', enable_rosout=False,
                start_parameter_services=False)
    domain = node.context.get_domain_id()
    topics = [c.resolve(t, namespace) for t in c.RIG_TOPICS]
    try:
        deadline = time.monotonic() + wait_s
        named = None
        while wait_s >= 0:
            found = []
            for name, ns in node.get_node_names_and_namespaces():
                if ns == namespace and not name.startswith('_maglev_occupancy'):
                    found.append(f'{ns.rstrip("/")}/{name}: a node in {namespace}')
            for topic in topics:
                for kind, infos in (('publishes', node.get_publishers_info_by_topic(topic)),
                                    ('subscribes to', node.get_subscriptions_info_by_topic(topic))):
                    for info in infos:
                        who = f'{info.node_namespace.rstrip("/")}/{info.node_name}'
                        if not info.node_name.startswith('_maglev_occupancy'):
                            found.append(f'{who}: {kind} {topic}')
            now = time.monotonic()
            if found and named is None:
                named = now + 1.0          # endpoints come before their node's name
            if now > deadline or (found and (now > named or not any(
                    UNKNOWN_NODE in f for f in found))):
                return domain, sorted(set(found))
            time.sleep(0.02)   # the answer soon after the wait ends
        return domain, []
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


LOCK_DIR = Path('/dev/shm') if Path('/dev/shm').is_dir() else Path('/tmp')


def claim_graph(domain: int, namespace: str):
    """One `maglev run` per DDS domain and namespace on this machine: two graphs with the
    same topic names would exchange samples (a plant taking another run's commands).
    The lock lives in a fixed place (/dev/shm, where Fast DDS's shared memory is; not
    TMPDIR) and is keyed by the domain id as rcl reads it (:mod:`.occupied`), so no change
    of the caller's environment gets round it. Returns the open lock file (held until the
    process exits); OccupiedError if taken."""
    import fcntl
    path = LOCK_DIR / f'maglev-run-domain{int(domain)}{namespace.replace("/", "_")}.lock'
    fh = open(path, 'a+')
    try:
        fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        fh.seek(0)
        other = fh.read().strip() or '?'
        fh.close()
        raise OccupiedError(f'another maglev run (pid {other}) uses ROS_DOMAIN_ID={domain} and '
                       f'namespace {namespace}: its nodes would answer ours. Wait for it, '
                       f'or give this run another --namespace or ROS_DOMAIN_ID') from None
    fh.seek(0)
    fh.truncate()
    fh.write(str(os.getpid()))
    fh.flush()
    return fh


# the check's niceness where we may raise it (root, CAP_SYS_NICE): the node processes import
# meanwhile on the same cores, and every one waits for the check's answer at its gate
CHECK_NICE = -10


def start_occupancy_check(env: dict[str, str], namespace: str) -> subprocess.Popen:
    """Ask the DDS graph the nodes will join who is on our topics already
    (:mod:`maglev_tools.run.occupied`), in the background while the run is prepared; ahead
    of the nodes' imports for the CPU if we may (:data:`CHECK_NICE`)."""
    check = subprocess.Popen([sys.executable, '-m', 'maglev_tools.run.occupied', namespace],
                             env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:         # its threads, all started later by its main thread, inherit the niceness
        os.setpriority(os.PRIO_PROCESS, check.pid, CHECK_NICE)
    except OSError:
        pass     # no permission: the check shares the cores with the imports, and is slower
    return check


def occupancy(check: subprocess.Popen) -> tuple[int, list[str]]:
    """(domain id, what is on our topics) from :func:`start_occupancy_check`."""
    try:
        out, err = check.communicate(timeout=60)
        answer = json.loads(out)
        return int(answer['domain']), list(answer['found'])
    except subprocess.TimeoutExpired:
        check.kill()
        check.wait()
        raise OccupiedError('the check of the ROS graph for other nodes on our topics '
                       '(maglev_tools.run.occupied) did not answer within 60 s') from None
    except (ValueError, KeyError, TypeError):
        raise OccupiedError(f'the check of the ROS graph for other nodes on our topics '
                       f'(maglev_tools.run.occupied) failed: {err.strip()[-500:]}') from None


def refuse_occupied(domain: int, found: list[str], namespace: str) -> None:
    """OccupiedError naming what is on our topics already, if anything."""
    if found:
        raise OccupiedError(f'ROS_DOMAIN_ID={domain} already has nodes on this run\'s topics '
                       f'({namespace}): ' + '; '.join(found[:8])
                       + ('; ...' if len(found) > 8 else '') + '. They would exchange '
                       'samples with this run (a run killed without its nodes, a launch, a '
                       'node started by hand): stop them, or use another --namespace or '
                       'ROS_DOMAIN_ID')


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    # MAGLEV_GRAPH_CHECK_S: the wait [s]; negative: no look at all (tests of the nodes' own
    # check, runtime.crowded)
    wait = float(os.environ.get('MAGLEV_GRAPH_CHECK_S', WAIT_S))
    domain, found = occupants(argv[0] if argv else '/maglev', wait)
    print(json.dumps({'domain': domain, 'found': found}))
    return 0


if __name__ == '__main__':
    sys.exit(main())
