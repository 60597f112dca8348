"""What every serial sensor driver node shares: its port opened from the `port`, `baud`
and `reconnect_period` parameters in a thread of its own (links.SerialLink), the link's
state in the log, the port closed on destroy, and the diagnostics' first question: is the
port there, and is a frame arriving?"""

from jethr2_hw.links import SerialLink
from jethr2_msgs_py.ros_node import LeanNode


class SerialSensorNode(LeanNode):
    """Subclasses declare their parameters into self.values, parse in on_bytes (called from
    the link's thread), set self.last_frame_ns on each frame, then call start_link()."""

    last_frame_ns = None

    def start_link(self):
        self.link = SerialLink(self.values['port'], self.values['baud'], self.on_bytes,
                               self.on_link_state, self.values['reconnect_period'])
        self.link.start()

    def destroy_node(self):
        self.link.stop()
        super().destroy_node()

    def on_bytes(self, data):
        raise NotImplementedError

    def on_link_state(self, connected, message):
        if connected:
            self.get_logger().info(message)
        else:
            self.get_logger().error(message)

    def stream_problem(self, now_ns, no_frame_hint):
        """Why the stream is down (for an ERROR status), or None while frames arrive."""
        if not self.link.connected:
            return self.link.last_error or 'not connected'
        if self.last_frame_ns is None or now_ns - self.last_frame_ns > self.values['stale_timeout'] * 1e9:
            return f'no valid frame: {no_frame_hint}'
        return None
