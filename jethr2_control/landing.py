"""Touchdown detection for the hover mission's landing, from the IMU and the height estimate
alone (PX4's land detector). No ROS here."""

from jethr2_control.altitude import HeightEstimator
from jethr2_control.config import ControllerConfig
from jethr2_msgs_py.contract import GRAVITY

TOUCHDOWN_LEAD_M = 0.02  # the setpoint this far below the estimate: the ground holds us up


class TouchdownDetector:
    """Near the ground, the feet's strike shows in the IMU at once (an upward kick the fans
    did not make); a landing too soft for that shows as a descent that stopped while the
    setpoint went on down, for touchdown_time_s. With the rangefinder lost, the height the
    IMU alone carries drifts by a decimetre or more in a few seconds: the stopped descent then
    counts below a gate widened by the estimate's own uncertainty. The strike does not: a
    jolt in the air (an ankle's backlash taken up) kicks as hard as a soft touchdown, and a
    touchdown taken in the air drops the robot. The height loop drives the estimate's climb
    rate, so that rate stops only where the ground stops the robot."""

    def __init__(self, config: ControllerConfig):
        self.config = config
        self.since_ns: int | None = None  # when the descent stopped, near the ground

    def reset(self) -> None:
        self.since_ns = None

    def update(self, height: HeightEstimator, vertical_specific_force: float,
               accel_asked_m_s2: float, setpoint_m: float, now_ns: int) -> bool:
        """Whether the robot has touched down: vertical_specific_force [m/s^2] as the IMU
        reads it, accel_asked_m_s2 what the height loop last asked for."""
        cfg = self.config
        slow = 0.5 * min(cfg.descent_rate_m_s, cfg.touchdown_rate_m_s)
        gate, blind = cfg.touchdown_height_m, height.range_lost(now_ns)
        if blind:
            gate += cfg.blind_touchdown_sigmas * height.height_sigma
        if height.height > gate:
            self.since_ns = None
            return False
        kick = vertical_specific_force - GRAVITY - accel_asked_m_s2
        if height.height <= cfg.touchdown_height_m and kick > cfg.touchdown_accel_m_s2:
            return True
        stopped = (height.climb_rate > -slow
                   and setpoint_m < height.height - TOUCHDOWN_LEAD_M)
        if not stopped:
            self.since_ns = None
            return False
        if self.since_ns is None:
            self.since_ns = now_ns
        return now_ns - self.since_ns >= cfg.touchdown_time_s * 1e9
