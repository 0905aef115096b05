"""The controller's side of the constraint explorer's command stream.

In lockstep the explorer publishes a command for every tick (stamped with it) and the
controller waits for it, and for every constraint it says it has published; outside lockstep
the controller follows the newest command while it is fresh (``stale_s``), else the task's.
"""

from __future__ import annotations

from sensor_msgs.msg import JointState

from visarm_ros import topics
from visarm_ros.codecs import decode_explorer_command
from visarm_ros.convert import stamp_ns


class ExplorerLink:
    """Explorer commands received by ``node`` (its :meth:`decoded`, ``names``), for ``arb``."""

    def __init__(self, node, arb, stale_s: float):
        self.node, self.arb, self.stale_s = node, arb, float(stale_s)
        self.cmds: dict[int, JointState] = {}  # tick ns -> the explorer's command for it

    def subscribe(self, on_new):
        """Subscribe to the explorer's commands (``on_new()`` after each); the subscription."""

        def cb(msg: JointState) -> None:
            ns = stamp_ns(msg.header.stamp)
            if ns > self.node.last_tick:
                self.cmds[ns] = msg
                if not self.node.p.lockstep:  # only the newest matters
                    self.cmds = {ns: msg}
            on_new()

        return self.node.create_subscription(
            JointState, topics.EXPLORER_COMMAND, cb, topics.RELIABLE
        )

    def _decode(self, msg: JointState):
        """(ready, joint command or None) of one explorer command."""
        c = self.node.decoded(
            lambda m: decode_explorer_command(m, self.node.names), msg, "explorer command"
        )
        if c is None:
            return True, None
        if c.constraints_published > len(self.arb.constraints):
            return False, None  # a constraint it published is not in yet
        return True, c.q

    def for_tick(self, ns: int):
        """Lockstep: (ready, joint command or None) of the explorer for tick ``ns``."""
        msg = self.cmds.get(ns)
        if msg is None:
            return False, None
        ready, q = self._decode(msg)
        if ready:
            self.cmds = {k: v for k, v in self.cmds.items() if k > ns}
        return ready, q

    def newest(self, t: float):
        """Outside lockstep: the newest command if at most ``stale_s`` [s] older than ``t``."""
        if not self.cmds:
            return None
        ns, msg = max(self.cmds.items())
        if t - ns * 1e-9 > self.stale_s:
            return None
        return self._decode(msg)[1]
