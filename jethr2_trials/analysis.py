"""Takeoff-trial analysis from a rosbag2 bag (sim or hardware), with rosbags; no rclpy.

Everything is computed from the bag alone. Attitude comes from ground truth when the bag
has it (sim) and from the IMU otherwise; liftoff from ground-truth height, or (hardware)
from the IMU with the controller's own liftoff detector. Metrics that need ground truth
are None in a hardware bag, not guessed.
"""
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

from jethr2_control.config import ControllerConfig
from jethr2_control.takeoff import LiftoffDetector
from jethr2_msgs_py import contract
from jethr2_msgs_py.robot_model import foot_pitch
from jethr2_msgs_py.rotations import euler_from_quaternion, rotation_matrix, wrap_angle

LIFTOFF_HEIGHT_M = 0.01  # ground-truth climb that counts as liftoff
PHENOMENA_WINDOW_S = 1.5  # the paper's dive and spin show within this after liftoff
CLIMB_WINDOW_S = 2.0  # the paper mission's climb, as trial_campaign judges it
# A window's end includes a sample this close to it: the same instant reads 2.74 s from a
# bag's nanosecond stamps and 2.7400000000000002 s from the offline loop's sums.
WINDOW_END_TOLERANCE_S = 1e-6
# the soles touch a little above the standing height: in the air the legs' position loops
# carry no weight, standing they give under it by about 1-2 cm
TOUCHDOWN_HEIGHT_M = 0.03
HOVER_BAND_M = 0.05
# where the paper reads its numbers, in s after liftoff
PAPER_PITCH_WINDOW_S = (1.5, 2.2)
PAPER_FOOT_WINDOW_S = (1.3, 2.2)
PAPER_YAW_WINDOW_S = (0.5, 2.2)  # "within 5 cm of the hover height"
ANGLES = ('roll', 'pitch', 'yaw')


class TakeoffRefused(RuntimeError):
    """The controller would not arm or take off, and said why (a robot standing tilted
    beyond max_standing_tilt_deg, say): an outcome of the trial, not a fault."""


@dataclass
class Series:
    t: np.ndarray  # s, header stamps
    values: np.ndarray


@dataclass
class Trial:
    attitude: Series  # roll, pitch, yaw [rad]
    attitude_source: str
    height: Series  # base_link z [m] (ground truth only)
    fan_thrust: Series  # commanded thrust per fan [N], columns in contract.FAN_NAMES order
    foot_pitch: Series  # commanded foot pitch in base_link, left and right [rad]
    imu_vertical_force: Series  # world-vertical specific force [m/s^2]


def stamp_s(msg: Any) -> float:
    """A stamped message's header stamp [s]."""
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


def _series(rows: list[tuple[float, Any]]) -> Series:
    """Rows (stamp, value) in stamp order, each stamp once: a lockstep resend repeats an IMU
    sample and the commands that answer it, and how often depends on the machine's load."""
    if not rows:
        return Series(np.zeros(0), np.zeros((0, 0)))
    rows = list({r[0]: r for r in reversed(rows)}.values())  # the first of each stamp
    rows.sort(key=lambda r: r[0])
    return Series(np.array([r[0] for r in rows]), np.array([r[1] for r in rows], dtype=float))


def load_trial(bag_path: str | Path) -> Trial:
    typestore = get_typestore(Stores.ROS2_JAZZY)
    rows: dict[str, list[tuple[float, Any]]] = {
        key: [] for key in ('odom', 'odom_z', 'imu', 'imu_z', 'fans', 'feet')}
    read = (contract.TOPIC_GROUND_TRUTH, contract.TOPIC_IMU, contract.TOPIC_FAN_COMMANDS,
            contract.TOPIC_JOINT_COMMANDS)
    with AnyReader([Path(bag_path)], default_typestore=typestore) as reader:
        wanted = [c for c in reader.connections if c.topic.endswith(read)]
        for connection, _, raw in reader.messages(connections=wanted):
            topic = connection.topic
            msg: Any = reader.deserialize(raw, connection.msgtype)
            t = stamp_s(msg)
            if topic.endswith(contract.TOPIC_GROUND_TRUTH):
                o = msg.pose.pose.orientation
                rows['odom'].append((t, euler_from_quaternion((o.x, o.y, o.z, o.w))))
                rows['odom_z'].append((t, msg.pose.pose.position.z))
            elif topic.endswith(contract.TOPIC_IMU):
                o, a = msg.orientation, msg.linear_acceleration
                q = (o.x, o.y, o.z, o.w)
                rows['imu'].append((t, euler_from_quaternion(q)))
                rows['imu_z'].append((t, (rotation_matrix(q) @ np.array([a.x, a.y, a.z]))[2]))
            elif topic.endswith(contract.TOPIC_FAN_COMMANDS):
                thrust = dict(zip(msg.name, msg.effort))
                rows['fans'].append((t, [thrust.get(n, 0.0) for n in contract.FAN_NAMES]))
            elif topic.endswith(contract.TOPIC_JOINT_COMMANDS):
                position = dict(zip(msg.name, msg.position))
                if all(n in position for n in contract.JOINT_NAMES):
                    rows['feet'].append((t, [foot_pitch(position, leg) for leg in contract.LEGS]))
    has_truth = bool(rows['odom'])
    return Trial(
        attitude=_series(rows['odom'] if has_truth else rows['imu']),
        attitude_source='ground_truth' if has_truth else 'imu',
        height=_series(rows['odom_z']),
        fan_thrust=_series(rows['fans']),
        foot_pitch=_series(rows['feet']),
        imu_vertical_force=_series(rows['imu_z']),
    )


def standing_time_s(controller_parameters: Mapping[str, Any] | None = None) -> float:
    """How long tvc_controller stands between the takeoff command and the fans' start
    [s]: its takeoff_delay_s, from controller_parameters or its default."""
    return (controller_parameters or {}).get(
        'takeoff_delay_s', ControllerConfig().takeoff_delay_s)


def takeoff_time(trial: Trial) -> float | None:
    """Stamp of the first fan command above zero thrust, or None."""
    fans = trial.fan_thrust
    above: Any = np.nonzero(fans.values.max(axis=1) > 0.0)[0] if len(fans.t) else []
    return float(fans.t[above[0]]) if len(above) else None


def _reference(series: Series, takeoff_t: float) -> Any:
    """The value at the first sample after the takeoff stamp: what came before may be
    missing from a bag (published before the recorder matched), what came after is not."""
    index = np.searchsorted(series.t, takeoff_t, side='right')
    return series.values[min(int(index), len(series.t) - 1)]


def liftoff_time(trial: Trial, takeoff_t: float) -> tuple[float | None, float | None]:
    if len(trial.height.t):
        ground = float(_reference(trial.height, takeoff_t))
        after = np.nonzero((trial.height.t >= takeoff_t)
                           & (trial.height.values > ground + LIFTOFF_HEIGHT_M))[0]
        return (float(trial.height.t[after[0]]) if len(after) else None), ground
    cfg = ControllerConfig()
    detector = LiftoffDetector(cfg.liftoff_accel_margin_m_s2, cfg.liftoff_confirm_samples)
    for t, force in zip(trial.imu_vertical_force.t, trial.imu_vertical_force.values):
        if t >= takeoff_t and detector.update(force):
            return float(t), None
    return None, None


def _value_at(series: Series, t: float) -> float | None:
    index = np.searchsorted(series.t, t)
    return float(series.values[index]) if index < len(series.t) else None


def _crop(series: Series, end_t: float) -> Series:
    keep = series.t <= end_t
    return Series(series.t[keep], series.values[keep])


def compute_metrics(trial: Trial, duration_s: float | None = None,
                    hover_height_m: float | None = None,
                    hover_time_s: float | None = None) -> dict[str, Any]:
    """Metrics of a trial; with duration_s, of the window [takeoff, takeoff + duration_s]
    only, so that what the bag holds past the end does not count. With hover_height_m
    (a hover mission), also how it reached, held and left that height (hover_metrics)."""
    takeoff_t = takeoff_time(trial)
    if takeoff_t is not None and duration_s is not None:
        end_t = takeoff_t + duration_s
        trial = Trial(_crop(trial.attitude, end_t), trial.attitude_source,
                      _crop(trial.height, end_t), _crop(trial.fan_thrust, end_t),
                      _crop(trial.foot_pitch, end_t), _crop(trial.imu_vertical_force, end_t))
    metrics = {'attitude_source': trial.attitude_source, 'takeoff_time_s': takeoff_t,
               'liftoff_time_s': None, 'height_at_liftoff_plus_2s_m': None,
               'max_height_m': None}
    if takeoff_t is None:
        return metrics
    lift_t, ground = liftoff_time(trial, takeoff_t)
    if lift_t is None:
        return metrics
    metrics['liftoff_time_s'] = lift_t - takeoff_t  # after the takeoff command
    if ground is not None:
        at_2s = _value_at(trial.height, lift_t + 2.0)
        metrics['height_at_liftoff_plus_2s_m'] = None if at_2s is None else at_2s - ground
        metrics['max_height_m'] = float(trial.height.values.max() - ground)
    t, degrees = attitude_after_liftoff(trial, takeoff_t, lift_t)
    for name, values in zip(ANGLES, degrees):
        metrics[f'{name}_min_deg'] = float(values.min())
        metrics[f'{name}_max_deg'] = float(values.max())
        metrics[f'{name}_final_deg'] = float(values[-1])
    window = t <= PHENOMENA_WINDOW_S + WINDOW_END_TOLERANCE_S
    metrics['pitch_max_within_1_5s_deg'] = float(degrees[1][window].max())
    metrics['yaw_abs_max_within_1_5s_deg'] = float(np.abs(degrees[2][window]).max())
    climb = t <= CLIMB_WINDOW_S + WINDOW_END_TOLERANCE_S
    for name, values in zip(ANGLES, degrees):
        metrics[f'{name}_abs_max_within_2s_deg'] = float(np.abs(values[climb]).max())
    if ground is not None:
        climbing = (trial.height.t >= lift_t) & (
            trial.height.t <= lift_t + CLIMB_WINDOW_S + WINDOW_END_TOLERANCE_S)
        metrics['max_height_within_2s_m'] = float(trial.height.values[climbing].max() - ground)
    metrics.update(paper_numbers(trial, lift_t, t, degrees))
    if hover_height_m is not None and ground is not None:
        metrics.update(hover_metrics(trial, lift_t, ground, t + lift_t, degrees,
                                     hover_height_m, hover_time_s or 0.0))
    return metrics


def paper_numbers(trial: Trial, lift_t: float, attitude_t: np.ndarray,
                  degrees: tuple[np.ndarray, ...]) -> dict[str, Any]:
    """The four numbers the paper gives for its flights with both loops on (Sec. IV), from
    liftoff: the pitch it settles at (mean over 1.5-2.2 s, where the paper reads it), the
    mean foot pitch after 1.3 s (to 2.2 s), and the yaw oscillation (half its peak-to-peak
    from 0.5 to 2.2 s); the height at 2 s is height_at_liftoff_plus_2s_m. None where the
    flight is shorter."""
    def mean_in(t: np.ndarray, values: np.ndarray, start: float, end: float) -> float | None:
        keep = (t >= start) & (t <= end)
        return float(values[keep].mean()) if keep.any() else None
    settled = mean_in(attitude_t, degrees[1], *PAPER_PITCH_WINDOW_S)
    feet = trial.foot_pitch
    foot = (mean_in(feet.t - lift_t, np.degrees(feet.values.mean(axis=1)), *PAPER_FOOT_WINDOW_S)
            if len(feet.t) else None)
    keep = (attitude_t >= PAPER_YAW_WINDOW_S[0]) & (attitude_t <= PAPER_YAW_WINDOW_S[1])
    yaw = float(np.ptp(degrees[2][keep]) / 2) if keep.any() else None
    return {'pitch_settled_deg': settled, 'foot_pitch_mean_settled_deg': foot,
            'yaw_oscillation_deg': yaw}


def hover_metrics(trial: Trial, lift_t: float, ground: float | None, attitude_t: np.ndarray,
                  degrees: tuple[np.ndarray, ...], hover_height_m: float,
                  hover_time_s: float) -> dict[str, Any]:
    """The last fan command's largest thrust (a landed robot's fans are at 0), and from
    ground truth: when the height first came within HOVER_BAND_M of hover_height_m
    (after liftoff), the RMS height error over the hover_time_s that follow, the touchdown
    (the first return within TOUCHDOWN_HEIGHT_M of the standing height after that) and the
    vertical speed of the 0.1 s before it, and the largest |roll|, |pitch|, |yaw| from 1 s
    after liftoff to touchdown."""
    t, height = trial.height.t, trial.height.values - ground
    metrics = dict.fromkeys(('final_fan_thrust_max_n', 'time_to_hover_height_s',
                             'hover_rms_height_error_m',
                             'touchdown_time_s', 'touchdown_vertical_speed_m_s',
                             'roll_abs_max_flight_deg', 'pitch_abs_max_flight_deg',
                             'yaw_abs_max_flight_deg'))
    metrics['final_fan_thrust_max_n'] = float(trial.fan_thrust.values[-1].max())
    near = np.nonzero((t >= lift_t) & (np.abs(height - hover_height_m) <= HOVER_BAND_M))[0]
    if not len(near):
        return metrics
    reached_t = float(t[near[0]])
    metrics['time_to_hover_height_s'] = reached_t - lift_t
    hold = (t >= reached_t) & (t <= reached_t + hover_time_s)
    metrics['hover_rms_height_error_m'] = float(np.sqrt(np.mean((height[hold] - hover_height_m) ** 2)))
    down = np.nonzero((t > reached_t) & (height <= TOUCHDOWN_HEIGHT_M))[0]
    end_t = float(t[-1])
    if len(down):
        i = down[0]
        end_t = float(t[i])
        metrics['touchdown_time_s'] = end_t - lift_t
        j = max(0, int(np.searchsorted(t, end_t - 0.1)) - 1)
        metrics['touchdown_vertical_speed_m_s'] = float(
            abs(height[i] - height[j]) / max(t[i] - t[j], 1e-9))
    flight = (attitude_t >= lift_t + 1.0) & (attitude_t <= end_t)
    if flight.any():
        for name, values in zip(ANGLES, degrees):
            metrics[f'{name}_abs_max_flight_deg'] = float(np.abs(values[flight]).max())
    return metrics


def attitude_after_liftoff(trial: Trial, takeoff_t: float,
                           lift_t: float) -> tuple[np.ndarray, tuple[np.ndarray, ...]]:
    """(t since liftoff [s], (roll, pitch, yaw) [deg]) from liftoff on; yaw relative to
    the yaw at takeoff, unwrapped so that a spin reads as a spin."""
    att = trial.attitude
    yaw0 = _reference(att, takeoff_t)[2]
    after = att.t >= lift_t
    yaw = np.unwrap([wrap_angle(y - yaw0) for y in att.values[after, 2]])
    return att.t[after] - lift_t, tuple(
        np.degrees(v) for v in (att.values[after, 0], att.values[after, 1], yaw))


def liftoff_and_takeoff(trial: Trial) -> tuple[float | None, float | None]:
    """(takeoff stamp, liftoff stamp) or Nones."""
    takeoff_t = takeoff_time(trial)
    if takeoff_t is None:
        return None, None
    return takeoff_t, liftoff_time(trial, takeoff_t)[0]
