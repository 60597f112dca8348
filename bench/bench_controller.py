"""Controller step time: TvcController.update() for airborne IMU samples, no ROS.

Prints median and p99 in microseconds. Run: ./tasks bench controller (figures: bench/README.md)."""
import math
import statistics
import time

from jethr2_control.controller import TvcController
from jethr2_msgs_py import resources
from jethr2_msgs_py.contract import GRAVITY
from jethr2_msgs_py.robot_model import RobotModel, load_postures
from jethr2_msgs_py.rotations import quaternion_from_euler
from jethr2_msgs_py.samples import ImuSample

SAMPLES = 20000
PERIOD_NS = 4_000_000


def main():
    postures, _ = load_postures(resources.config_path('postures.yaml'))
    controller = TvcController.with_overrides({'joint_states_timeout_s': 0.0}, postures,
                               RobotModel.from_file(resources.urdf_path()))

    def sample(k):
        attitude = quaternion_from_euler(0.01 * math.sin(k / 50), 0.03 * math.sin(k / 40),
                                         0.05 * math.sin(k / 70))
        return ImuSample(k * PERIOD_NS, tuple(attitude), (0.01, -0.02, 0.03),
                         (0.1, 0.0, GRAVITY + 1.5))
    controller.update(sample(0), 0)
    controller.arm(True, 0)
    controller.takeoff()
    times = []
    for k in range(1, SAMPLES + 1):
        s = sample(k)
        start = time.perf_counter_ns()
        controller.update(s, k * PERIOD_NS)
        times.append((time.perf_counter_ns() - start) / 1000)
    times.sort()
    print(f'controller step: median {statistics.median(times):.1f} us, '
          f'p99 {times[int(0.99 * len(times))]:.1f} us over {SAMPLES} airborne samples '
          f'(budget at 250 Hz: 4000 us)')


if __name__ == '__main__':
    main()
