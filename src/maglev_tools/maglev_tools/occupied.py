"""Who is already on a run's topics? (`python -m maglev_tools.occupied NAMESPACE`)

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
import sys
import time

WAIT_S = 1.5           # discovery of the participants already there (Fast DDS, localhost)
UNKNOWN = '_NODE_NAME_UNKNOWN_'   # rmw's name of an endpoint whose node is not known yet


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
        while True:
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
                    UNKNOWN in f for f in found))):
                return domain, sorted(set(found))
            time.sleep(0.1)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    domain, found = occupants(argv[0] if argv else '/maglev')
    print(json.dumps({'domain': domain, 'found': found}))
    return 0


if __name__ == '__main__':
    sys.exit(main())
