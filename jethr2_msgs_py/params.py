"""Parameter specifications, free of rclpy: name, default, description and range.

Pure modules define their parameters with these; node shells turn them into
ROS parameter declarations with descriptors (jethr2_msgs_py.ros_node).
"""
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class ParamSpec:
    name: str
    default: Any
    description: str
    min: float | None = None
    max: float | None = None
    choices: tuple = ()
    read_only: bool = False
    unit: str = ''  # SI or as the device counts ('m', 'N/rad', 'us'); '' for none

    def described(self) -> str:
        """The description with its unit, as ROS and the docs show it."""
        return f'{self.description} [{self.unit}]' if self.unit else self.description

    def check(self, value: Any) -> str | None:
        """The reason value is not acceptable, or None."""
        if self.choices and value not in self.choices:
            return f'{self.name} must be one of {", ".join(map(str, self.choices))}, not {value!r}'
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            if self.min is not None and value < self.min:
                return f'{self.name} = {value} is below its minimum {self.min}'
            if self.max is not None and value > self.max:
                return f'{self.name} = {value} is above its maximum {self.max}'
        return None


def defaults(specs: Iterable[ParamSpec]) -> dict[str, Any]:
    return {spec.name: spec.default for spec in specs}


# Every node process's own scheduling (jethr2_msgs_py.ros_node.run_node applies them): knobs
# for the robot's computer, off by default.
SCHEDULING_PARAMETERS = (
    ParamSpec('realtime_priority', 0, "SCHED_FIFO priority of every thread of the node's "
              'process (it needs CAP_SYS_NICE or an RLIMIT_RTPRIO that allows it; refused, it '
              'warns and runs on); 0 = the normal scheduler', 0, 99, read_only=True),
    ParamSpec('cpu_affinity_mask', 0, "CPUs the node's process may run on, as taskset's mask "
              '(bit n = CPU n: 2 = CPU 1 alone, 3 = CPUs 0 and 1); 0 = any', 0, 2**31 - 1,
              read_only=True),
)
