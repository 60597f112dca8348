"""What controller/status carries: the controller's state after its last step, flat and in
a fixed key order, for the node's status topic and the reviews. No ROS here.

Keys: phase, the failsafe's reason and action, the flight's first fault trigger and its
stamp [s] (NaN: none), whether an IMU gap is being ridden through, the rangefinder's
problem; measured attitude, setpoints and errors [deg]; height [m]; the thrust and the
lift learnt per modelled newton (LiftLearner); each law's P, I and D
contributions (0 where the law did not run that step): foot pitch [deg] for pitch and yaw,
foot-fan thrust difference [N] for roll, vertical acceleration [m/s^2] for the height; and
the saturation flags of each law and each actuator.
"""
from __future__ import annotations

import math
from typing import Any, Protocol

from jethr2_control.altitude import AltitudeControl, HeightEstimator
from jethr2_control.attitude_control import AttitudeControl, StepRecord
from jethr2_control.config import ControllerConfig
from jethr2_control.supervisor import Status
from jethr2_msgs_py import contract
from jethr2_msgs_py.rotations import euler_from_quaternion, wrap_angle
from jethr2_msgs_py.samples import ImuSample

Telemetry = dict[str, float | bool | str]
# each law's terms: (name, the law its flag in laws_run names, unit in the key)
LAW_TERMS = (('pitch', 'attitude', 'deg'), ('yaw', 'attitude', 'deg'), ('roll', 'roll', 'n'),
             ('height', 'height', 'm_s2'))


class Observed(Protocol):
    """What telemetry reads of the controller (TvcController has it)."""
    config: ControllerConfig
    status: Status
    supervisor: Any  # supervisor.Supervisor
    last_sample: ImuSample | None
    step: StepRecord
    commands: Any  # controller.Commands, None before the first step
    thrust_n: float
    height: HeightEstimator
    altitude: AltitudeControl
    attitude: AttitudeControl


def telemetry(controller: Observed) -> Telemetry:
    c, deg = controller, math.degrees
    status, sample, ran = c.status, c.last_sample, c.step.laws_run
    measured = (euler_from_quaternion(sample.orientation) if sample is not None
                else (math.nan,) * 3)
    setpoints = (*c.step.attitude_setpoint, c.attitude.yaw_setpoint)
    values: Telemetry = {
        'phase': status.phase.value, 'airborne': status.airborne,
        'touched_down': status.touchdown_stamp_ns is not None,
        'failsafe_reason': status.failsafe_reason, 'failsafe_action': status.failsafe_action,
        'fault_trigger': status.fault_trigger,
        'fault_stamp_s': (math.nan if status.fault_stamp_ns is None
                          else status.fault_stamp_ns * 1e-9),
        'riding_through': c.supervisor.riding_through, 'range_problem': c.height.range_problem}
    for axis, angle, setpoint in zip(('roll', 'pitch', 'yaw'), measured, setpoints):
        values[f'{axis}_deg'] = deg(angle)
        values[f'{axis}_setpoint_deg'] = deg(setpoint)
        values[f'{axis}_error_deg'] = deg(wrap_angle(angle - setpoint))
    height_setpoint = status.height_setpoint_m
    values.update({
        'height_estimate_m': c.height.height,
        'climb_rate_estimate_m_s': c.height.climb_rate,
        'height_setpoint_m': math.nan if height_setpoint is None else height_setpoint,
        'thrust_per_fan_n': c.thrust_n,
        'lift_gain': c.altitude.lift.gain,
        'roll_differential_n': status.roll_differential_n,
        'pitch_trim_n': status.pitch_trim_n,
        'foot_common_deg': deg(status.foot.common) if status.foot else 0.0,
        'foot_differential_deg': deg(status.foot.differential) if status.foot else 0.0})
    terms = {'pitch': (c.attitude.law.pitch.terms, deg), 'yaw': (c.attitude.law.yaw.terms, deg),
             'roll': (c.attitude.roll_law.terms, float), 'height': (c.altitude.loop.terms, float)}
    for name, law, unit in LAW_TERMS:
        values_of, scale = terms[name]
        for term, value in zip('pid', values_of):
            values[f'{name}_{term}_{unit}'] = scale(value) if law in ran else 0.0
    common, differential = c.attitude.law.saturated if 'attitude' in ran else (False, False)
    values.update({
        'pitch_law_saturated': common, 'yaw_law_saturated': differential,
        'roll_law_saturated': 'roll' in ran and c.attitude.roll_law.saturated,
        'pitch_trim_saturated': 'trim' in ran and c.attitude.trim.saturated,
        'collective_thrust_saturated': status.thrust_saturated})
    for leg, limited in zip(contract.LEGS, c.step.feet_limited):
        values[f'{leg}_ankle_pitch_saturated'] = limited
    top = c.config.max_fan_thrust_n
    thrusts = c.commands.fan_thrusts_n if c.commands else {}
    for name in contract.FAN_NAMES:
        thrust = thrusts.get(name, 0.0)
        values[f'{name}_saturated'] = c.thrust_n > 0.0 and not 0.0 < thrust < top
    return values
