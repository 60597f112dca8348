"""When the simulated plant steps: the pacing rules of sim_plant, without ROS.

The node tells a Pacer what it published and what was answered, asks it on every poll
(and after every answer) what to do, and does it:
- lockstep: after an IMU sample is published, step only once joint_commands and
  fan_commands stamped with that sample's stamp have arrived (as PX4 SITL does). An
  unanswered sample is resent every resend_ns; after timeout_ns the plant steps anyway,
  counted. Until both topics have answered a sample it runs in real time, so that a
  plant started alone still moves.
- realtime: one IMU period per IMU period of wall time, catching up at most
  REALTIME_CATCH_UP periods after a stall.
- fast: as fast as the physics goes (the node bounds the wall time per poll).
A sample the node withholds (an injected IMU dropout) has no answer to wait for: lockstep
then steps in real time until the next published sample, so that a controller's
watchdog sees the silence at the pace it would on the robot.
Paused, no mode steps; an unanswered sample is still resent, so a late joiner gets it.
Times are nanoseconds: wall_ns on a steady clock, stamp_ns on the simulation clock.
"""
from __future__ import annotations

import enum

from jethr2_msgs_py import contract

MODES = ('lockstep', 'realtime', 'fast')
ANSWERED_TOPICS = (contract.TOPIC_JOINT_COMMANDS, contract.TOPIC_FAN_COMMANDS)
REALTIME_CATCH_UP = 5


class Action(enum.Enum):
    WAIT = 'wait'
    STEP = 'step'
    STEP_UNANSWERED = 'step unanswered'  # lockstep gave up waiting (timeout)
    RESEND = 'resend'  # publish the awaited sample again


class Pacer:
    def __init__(self, mode: str, imu_period_ns: int, resend_ns: int, timeout_ns: int):
        if mode not in MODES:
            raise ValueError(f'pacing {mode!r} is not one of {MODES}')
        self.mode = mode
        self.imu_period_ns = imu_period_ns
        self.resend_ns = resend_ns
        self.timeout_ns = timeout_ns
        self.counters = {'lockstep_resends': 0, 'lockstep_timeouts': 0,
                         'commands_stamped_ahead': 0}
        self.awaiting_stamp_ns: int | None = None  # the latest published sample
        self._answered = {topic: -1 for topic in ANSWERED_TOPICS}
        self._ever_answered = False
        self._first_sent_wall_ns = 0  # the timeout runs from here, resends do not restart it
        self._sent_wall_ns = 0
        self._next_wall_ns: int | None = None  # when realtime steps next
        self._withholding = False

    def published(self, stamp_ns: int, wall_ns: int) -> None:
        """The node published (or resent) the sample stamped stamp_ns at wall_ns."""
        if stamp_ns != self.awaiting_stamp_ns:
            self._first_sent_wall_ns = wall_ns
        if self._next_wall_ns is None:  # real time runs from the first sample
            self._next_wall_ns = wall_ns + self.imu_period_ns
        self.awaiting_stamp_ns = stamp_ns
        self._sent_wall_ns = wall_ns
        self._withholding = False

    def withheld(self, wall_ns: int) -> None:
        """The node made a sample and did not publish it (a dropout)."""
        if not self._withholding:
            self._next_wall_ns = wall_ns + self.imu_period_ns
        self._withholding = True

    def answer(self, topic: str, stamp_ns: int) -> bool:
        """Commands on topic answered the sample stamped stamp_ns. False (and counted) for
        a stamp of no sample published yet: it must not let lockstep run ahead."""
        if self.awaiting_stamp_ns is None or stamp_ns > self.awaiting_stamp_ns:
            self.counters['commands_stamped_ahead'] += 1
            return False
        self._answered[topic] = max(self._answered[topic], stamp_ns)
        # Both topics have answered some sample: a controller is there. Not "the latest
        # sample": running in real time until then, the plant has stepped on before an
        # answer comes in, and would never wait for one.
        if self.mode == 'lockstep' and min(self._answered.values()) >= 0:
            self._ever_answered = True
        return True

    def answered(self) -> bool:
        """Every answered topic has answered the latest published sample."""
        return (self.awaiting_stamp_ns is not None
                and min(self._answered.values()) >= self.awaiting_stamp_ns)

    def poll(self, wall_ns: int, paused: bool) -> Action:
        if self.awaiting_stamp_ns is None:
            return Action.STEP  # the first sample, paused or not: it shows the robot
        lockstep = self.mode == 'lockstep' and self._ever_answered and not self._withholding
        if lockstep and not paused and self.answered():
            return Action.STEP
        if paused or lockstep:
            if lockstep and not paused and wall_ns - self._first_sent_wall_ns >= self.timeout_ns:
                self.counters['lockstep_timeouts'] += 1
                return Action.STEP_UNANSWERED
            if wall_ns - self._sent_wall_ns >= self.resend_ns and not self.answered():
                self.counters['lockstep_resends'] += 1
                return Action.RESEND
            return Action.WAIT
        if self.mode == 'fast':
            return Action.STEP
        return self._realtime(wall_ns)

    def _realtime(self, wall_ns: int) -> Action:
        period = self.imu_period_ns
        assert self._next_wall_ns is not None  # set by the first published()
        if wall_ns < self._next_wall_ns:
            return Action.WAIT
        self._next_wall_ns = max(self._next_wall_ns + period,
                                 wall_ns - REALTIME_CATCH_UP * period)
        return Action.STEP
