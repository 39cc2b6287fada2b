"""Driver of test_graph.py's Ctrl-C test (run as a process): the three nodes as a graph in
namespace argv[1], until SIGINT. Prints `pgids {name: pgid}` once all of them publish."""

import faulthandler
import json
import signal
import sys

from isoglide_ros.tools.executables import NODES, Executables
from isoglide_ros.tools.process_graph import NodeGraph


def main():
    faulthandler.register(signal.SIGUSR1)   # the test asks for our stacks if we hang
    # Ctrl-C as a terminal's foreground program has it: a test run started as a background
    # job (`make test &`) hands SIGINT down ignored, and the driver would never see it
    signal.signal(signal.SIGINT, signal.default_int_handler)
    namespace = sys.argv[1]
    with NodeGraph(Executables.source(), stop_timeout=10.0) as graph:
        for name in NODES:
            graph.start(name, namespace=namespace)
        graph.wait_for_publishers([f'{namespace}/{topic}' for topic in (
            'joint_setpoints', 'joint_feedforward', 'joint_states')], timeout=60.0)
        print('pgids', json.dumps({n: p.pgid for n, p in graph.processes.items()}), flush=True)
        graph.wait(lambda: False, timeout=300.0, doing='running')


if __name__ == '__main__':
    main()
