"""Drive a managed node through lifecycle transitions, as `ros2 lifecycle set` does.

    python -m maglev_tools.run.lifecycle /maglev/hardware_driver configure activate

Each transition is asked for in order through the node's ``change_state`` service; the
first one refused (or not answered within ``--timeout`` s) ends the command with exit
code 1 and says which, and in what state the node is. `maglev run` and the launch file
bring the hardware driver up with it (graph.driver_transitions); ros2cli is not needed.
"""
from __future__ import annotations

import argparse
import os
import sys

TRANSITIONS = ('configure', 'activate', 'deactivate', 'cleanup', 'shutdown')


def change_states(node: str, transitions: list[str], timeout: float = 30.0) -> tuple[bool, str]:
    """Ask ``node`` (its full name) for each transition in turn: (all done, what happened)."""
    import rclpy
    from lifecycle_msgs.srv import ChangeState, GetState
    from rclpy.signals import SignalHandlerOptions
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    client = rclpy.create_node(f'maglev_lifecycle_{os.getpid()}',
                               start_parameter_services=False)
    try:
        change = client.create_client(ChangeState, f'{node}/change_state')
        get = client.create_client(GetState, f'{node}/get_state')
        if not change.wait_for_service(timeout_sec=timeout):
            return False, f'{node}: no lifecycle service within {timeout:g} s (is it running?)'
        done: list[str] = []
        for name in transitions:
            req = ChangeState.Request()
            req.transition.label = name     # by label, as ros2cli: rclpy refuses an unknown
                                            # one (an id not valid now crashes the node)
            future = change.call_async(req)
            rclpy.spin_until_future_complete(client, future, timeout_sec=timeout)
            if not future.done():
                return False, f'{node}: {name} not answered within {timeout:g} s'
            if not future.result().success:
                state = ''
                if get.wait_for_service(timeout_sec=2.0):
                    f = get.call_async(GetState.Request())
                    rclpy.spin_until_future_complete(client, f, timeout_sec=2.0)
                    if f.done():
                        state = f'; it is {f.result().current_state.label}'
                return False, (f'{node}: {name} refused{state} (its log says why)'
                               f'{"; done before: " + ", ".join(done) if done else ""}')
            done.append(name)
        return True, f'{node}: {", ".join(done)} done'
    finally:
        client.destroy_node()
        rclpy.try_shutdown()


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog='python -m maglev_tools.run.lifecycle',
                                description=__doc__.splitlines()[0])
    p.add_argument('node', help='the managed node, e.g. /maglev/hardware_driver')
    p.add_argument('transitions', nargs='+', choices=TRANSITIONS)
    p.add_argument('--timeout', type=float, default=30.0, help='[s] per transition')
    a = p.parse_args(argv)
    ok, what = change_states(a.node, a.transitions, a.timeout)
    print(what, file=sys.stdout if ok else sys.stderr, flush=True)
    return 0 if ok else 1


if __name__ == '__main__':
    sys.exit(main())
