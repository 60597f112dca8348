"""Parameter specifications, free of rclpy: name, default, description and range.

Pure modules define their parameters with these; node shells turn them into
ROS parameter declarations with descriptors (jethr2_msgs_py.ros_node).
"""
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import yaml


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


def parse_overrides(items: Sequence[str], specs: Iterable[ParamSpec], node: str,
                    own_flags: Mapping[str, str]) -> dict[str, Any]:
    """{name: value} of command-line NAME=VALUE items, each checked against its node's
    ParamSpec and typed like its default; a ValueError names what is wrong. A parameter
    that has a flag of its own (own_flags: name -> flag) is refused."""
    by_name = {spec.name: spec for spec in specs}
    values = {}
    for item in items:
        name, _, text = item.partition('=')
        if name not in by_name:
            raise ValueError(f'{node} has no parameter {name!r}')
        if name in own_flags:
            raise ValueError(f'{item}: {name} is set with {own_flags[name]}')
        default = by_name[name].default
        try:
            value = yaml.safe_load(text)
            value = ([type(default[0])(v) for v in value] if isinstance(default, (list, tuple))
                     else type(default)(value))
        except (TypeError, ValueError, yaml.YAMLError):
            raise ValueError(f'{item}: not a {type(default).__name__}') from None
        problem = by_name[name].check(value)
        if problem:
            raise ValueError(f'{item}: {problem}')
        values[name] = value
    return values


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
