"""The pitch trim of the waist fans: their thrust difference (front - rear) / 2 [N].

It carries the pitch torque of four equal fans on flat feet: the model's CoM, moved by
what the ankles measured standing, sits ahead of the thrust centre (eq. 3). With pitch
control on, a PD on the pitch error adds to it, since the feet cannot act before they clear
the ground. What the mission adds (the hover's learnt part, the paper's fade to the feet)
comes from the mission. Balance tells before a flight whether the trim has the room a
hover needs. No ROS here.
"""
from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

from jethr2_control.attitude import LowPass, Pid, clamp
from jethr2_control.config import ControllerConfig
from jethr2_control.model import ForceModelParameters, pitch_torque
from jethr2_msgs_py import contract
from jethr2_msgs_py.contract import GRAVITY


class TrimMission(Protocol):
    """What the mission decides of the trim (jethr2_control.missions)."""

    def waist_trim(self, trim_n: float, learned_n: float, waist_share: float) -> float: ...

    def spare_lift_n(self, airborne: bool, thrust_n: float,
                     flying_mass_kg: Callable[[], float]) -> float: ...


@dataclass(frozen=True)
class Balance:
    """Whether a robot, with its CoM where the ankles show it standing, can hover with its
    feet flat: the waist fans' pitch trim it needs at hover thrust against what they have
    there under max_fan_thrust_n, plus what the drift lean lets the feet carry without
    pushing it forward (feet pitched 2 max_lean_deg). The roll difference, unknown before
    the flight, takes its share of the same room: margin_n keeps it. Beyond, the feet carry
    the rest, their thrust pushes the robot forward, and it tips over on touchdown
    (docs/design/hover-and-landing.md). Trims are (front - rear) / 2 [N]."""
    com_ahead_of_model_m: float
    needed_n: float
    available_n: float
    margin_n: float
    move_m: float  # how far forward (negative: back) the CoM must move to keep the margin

    @property
    def left_n(self) -> float:
        """What the trim leaves of what the fans and the lean give (negative: short)."""
        return self.available_n - self.needed_n

    def warning(self) -> str | None:
        left = self.left_n
        if left >= self.margin_n:
            return None
        way = 'back' if self.move_m < 0 else 'forward'
        rest = (f'{-left:.1f} N short' if left < 0 else
                f'{left:.1f} N left for the roll difference (balance_margin_n {self.margin_n:g} N)')
        return (f'balance for a hover: the CoM {self.com_ahead_of_model_m * 1e3:.1f} mm ahead '
                f'of the model needs {self.needed_n:.1f} N of waist-fan trim at hover thrust; '
                f'the fans and the drift lean give {self.available_n:.1f} N, {rest}. The feet '
                f'may carry the rest, push the robot forward and tip it over on touchdown: '
                f'move mass until the CoM is {abs(self.move_m) * 1e3:.0f} mm further {way}')


class PitchTrim:
    def __init__(self, config: ControllerConfig, force_model: ForceModelParameters,
                 total_mass_kg: float):
        self.config = config
        self.total_mass_kg = total_mass_kg
        self.per_newton = pitch_torque(force_model, 1.0, 1.0, 1.0, 1.0, 0.0, 0.0) / (
            force_model.waist_fan_spacing)
        # four newtons of thrust per newton of each fan act at the CoM's error (eq. 3)
        self.per_newton_per_m = 4.0 / force_model.waist_fan_spacing
        # common foot pitch per newton of waist trim per fan: the same torque from the feet,
        # T L / (2 T (z_c - p_fz)) at any thrust T (eq. 3, small angles)
        self.foot_pitch_per_trim = force_model.waist_fan_spacing / (
            2.0 * (force_model.com[1] - force_model.foot_fan[1]))
        self.flight_per_newton = self.per_newton
        self.learned_n = 0.0
        self.feedforward_n = 0.0  # the last step's, for learn()
        self.limit_n = math.inf
        self.saturated = False
        self.pd = Pid(config.pitch_dt_kp, 0.0, config.pitch_dt_kd, 0.0)
        self.rate = LowPass(config.rate_filter_hz)

    def per_newton_at(self, com_ahead_of_model_m: float) -> float:
        """Waist-fan trim per newton of each fan that holds four equal fans' pitch torque
        about a CoM this far ahead of the model's (eq. 3)."""
        return self.per_newton + self.per_newton_per_m * com_ahead_of_model_m

    def start(self, com_ahead_of_model_m: float | None) -> None:
        """At the takeoff command: the flight's feed-forward about the CoM measured."""
        self.rate.reset()
        self.learned_n = 0.0
        self.flight_per_newton = self.per_newton_at(com_ahead_of_model_m or 0.0)

    def learn(self, step_n: float) -> None:
        """Adds step_n to the learnt trim unless the fans could not give it: while the
        trim the learnt part asks for, with the feed-forward, stood beyond the last step's
        limit, learning further out would only wind up, and the surplus would kick the
        robot in pitch as soon as the limit widens (the thrust dropping into the descent)."""
        learned = self.learned_n + step_n
        asked = abs(self.feedforward_n + learned)
        if asked > self.limit_n and asked > abs(self.feedforward_n + self.learned_n):
            return
        limit = self.config.max_pitch_trim_n
        self.learned_n = clamp(learned, -limit, limit)

    def update(self, mission: TrimMission, pitch_error: float, pitch_rate: float, dt: float,
               thrust_n: float, roll_differential_n: float, waist_share: float,
               airborne: bool, flying_mass_kg: Callable[[], float]) -> float:
        """The trim [N] for this step. It is free up to what the front fan and the foot fans
        have left (what the waist pair cannot carry goes to the feet: allocation); beyond,
        each newton of trim costs two of lift, which only the mission's spare lift may pay
        (flying_mass_kg(): the mass the fans carry in the air, asked only where it counts)."""
        cfg = self.config
        trim = 0.0
        if cfg.pitch_feedforward:
            trim = self.flight_per_newton * thrust_n
        self.feedforward_n = trim
        rate = self.rate.update(pitch_rate, dt)
        if cfg.enable_pitch_control:
            trim += self.pd.update(pitch_error, rate, dt)
        trim = mission.waist_trim(trim, self.learned_n, waist_share)
        room = cfg.max_fan_thrust_n - thrust_n
        free = 2 * room - abs(roll_differential_n)
        spare = mission.spare_lift_n(airborne, thrust_n, flying_mass_kg)
        limit = min(cfg.max_pitch_trim_n, max(0.0, free + max(0.0, spare) / 2))
        self.limit_n = limit
        self.saturated = abs(trim) > limit
        return clamp(trim, -limit, limit)

    def foot_feedforward(self, waist_share: float) -> float:
        """Common foot pitch [rad] for the feed-forward trim the waist fans no longer carry
        (1 - waist_share of it); 0 without the feed-forward."""
        if not self.config.pitch_feedforward:
            return 0.0
        return (1.0 - waist_share) * self.foot_pitch_per_trim * self.flight_per_newton

    def balance(self, com_ahead_of_model_m: float) -> Balance:
        """The hover-thrust pitch budget of a robot whose CoM sits this far ahead of the
        model (Balance), at the model's weight shared by the four fans."""
        cfg = self.config
        hover_n = self.total_mass_kg * GRAVITY / len(contract.FAN_NAMES)
        trim_per_newton = self.per_newton_at(com_ahead_of_model_m)
        room = max(0.0, min(cfg.max_pitch_trim_n, 2 * (cfg.max_fan_thrust_n - hover_n)))
        lean_share = 2 * math.radians(cfg.max_lean_deg) / self.foot_pitch_per_trim * hover_n
        needed, available = abs(trim_per_newton) * hover_n, room + lean_share
        short = max(0.0, needed + cfg.balance_margin_n - available)
        move = short / (self.per_newton_per_m * hover_n)
        return Balance(com_ahead_of_model_m, needed, available, cfg.balance_margin_n,
                       -math.copysign(move, trim_per_newton))
