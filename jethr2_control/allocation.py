"""Control allocation: what the laws ask for, in the fans' thrusts and the feet's pitch.

Inputs are the collective thrust per fan, the roll law's foot-fan thrust difference
(left - right) / 2 and the waist fans' pitch trim (front - rear) / 2, each in newtons, and
the attitude law's foot pitches. The saturation priorities: attitude before altitude. Each
pair's common part leaves room for its difference; what one pair cannot carry, the other
takes while it has room; a fan never goes below 0 or above max_fan_thrust_n. The feet
pitch only as far as they clear the ground. No ROS here.
"""
from collections.abc import Mapping

from jethr2_control.attitude import FootPitch, clamp
from jethr2_msgs_py import contract
from jethr2_msgs_py.robot_model import foot_pitch


def fan_thrusts(thrust_n: float, roll_differential_n: float, pitch_trim_n: float,
                max_fan_thrust_n: float) -> dict[str, float]:
    """Each fan's thrust [N] for a collective of thrust_n per fan. The differences ride on
    thrust and never start a fan: at thrust_n <= 0 every fan gets thrust_n."""
    thrusts = {name: thrust_n for name in contract.FAN_NAMES}
    if thrust_n > 0.0:
        top = max_fan_thrust_n
        difference, trim = roll_differential_n, pitch_trim_n
        waist = min(thrust_n, top - abs(trim))
        common = min(2 * thrust_n - waist, top - abs(difference))
        waist = min(2 * thrust_n - common, top - abs(trim))
        thrusts[contract.LEFT_FOOT_FAN] = clamp(common + difference, 0.0, top)
        thrusts[contract.RIGHT_FOOT_FAN] = clamp(common - difference, 0.0, top)
        thrusts[contract.WAIST_FRONT_FAN] = clamp(waist + trim, 0.0, top)
        thrusts[contract.WAIST_REAR_FAN] = clamp(waist - trim, 0.0, top)
    return thrusts


FOOT_FANS = (contract.LEFT_FOOT_FAN, contract.RIGHT_FOOT_FAN)


def without_fan(thrusts: Mapping[str, float], lost: str) -> dict[str, float]:
    """The thrusts with a lost fan at 0; a foot fan lost takes the other foot's with it:
    its roll torque is one that no fan left on the centre line can hold."""
    out = dict(thrusts)
    if lost:
        for fan in FOOT_FANS if lost in FOOT_FANS else (lost,):
            out[fan] = 0.0
    return out


def collective_saturation(per_fan_n: float, roll_differential_n: float, pitch_trim_n: float,
                          max_fan_thrust_n: float) -> int:
    """+1 where the collective asked for reaches into the room the differences keep at the
    top, -1 at the bottom, 0 between: the height loop's anti-windup."""
    headroom = (abs(roll_differential_n) + abs(pitch_trim_n)) / 2
    return int(per_fan_n >= max_fan_thrust_n - headroom) - int(per_fan_n <= headroom)


def feet_within_reach(foot: FootPitch, reach_rad: float) -> tuple[float, float]:
    """(left, right) foot pitch [rad] held within +-reach_rad (toe and heel clear)."""
    return clamp(foot.left, -reach_rad, reach_rad), clamp(foot.right, -reach_rad, reach_rad)


def ankle_targets(posture: Mapping[str, float], feet: tuple[float, float],
                  limits: Mapping[str, tuple[float, float]]) -> dict[str, float]:
    """Every joint's target: the posture's, the ankle pitches set so that each foot
    pitches by feet (left, right) in base_link, within the ankles' limits."""
    joints = dict(posture)
    for leg, pitch in zip(contract.LEGS, feet):
        name = f'{leg}_ankle_pitch'
        # foot pitch = hip_pitch + knee + ankle_pitch (shared +y axis)
        ankle = pitch - (foot_pitch(joints, leg) - joints[name])
        joints[name] = clamp(ankle, *limits[name])
    return joints


def feet_limited(joints: Mapping[str, float],
                 wanted: tuple[float, float] | None) -> tuple[bool, ...]:
    """Whether each foot (left, right) pitches other than wanted (a limit cut it); all False
    where no law asked."""
    return tuple(wanted is not None and abs(foot_pitch(joints, leg) - want) > 1e-9
                 for leg, want in zip(contract.LEGS, wanted or (0.0, 0.0)))
