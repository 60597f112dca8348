"""What one flight's bag says, for its review page (review_trial): the controller's status
stream, the timeline of events, how long each actuator was saturated, the diagnostics,
and the streams the plots draw. No rclpy: a bag from the sim, from hardware in the loop or
from the robot is read with rosbags, and what it lacks is listed, not guessed.

Times are seconds on the bag's own clock (header stamps: sim time in a sim bag, the
robot's clock otherwise), counted from the bag's first IMU or status stamp.
"""
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

from jethr2_control.supervisor import Phase
from jethr2_msgs_py import contract
from jethr2_msgs_py.convert import ns_from_time
from jethr2_msgs_py.robot_model import foot_pitch
from jethr2_trials.analysis import stamp_s

LEVELS = {0: 'OK', 1: 'WARN', 2: 'ERROR', 3: 'STALE'}
AIRBORNE_PHASES = frozenset({Phase.TAKEOFF.value, Phase.HOVER.value, Phase.LANDING.value,
                             Phase.FAILSAFE.value})
# the event a change into each phase is
PHASE_EVENTS = {Phase.ARMED.value: 'arm', Phase.TAKEOFF.value: 'takeoff',
                Phase.HOVER.value: 'hover', Phase.LANDING.value: 'landing',
                Phase.FAILSAFE.value: 'failsafe', Phase.EMERGENCY_STOP.value: 'e-stop',
                Phase.DISARMED.value: 'disarm'}
SATURATED_SUFFIX = '_saturated'


@dataclass
class Stream:
    """Samples of one topic: t [s on the bag's clock] and their values."""
    t: list = field(default_factory=list)
    values: list = field(default_factory=list)

    def add(self, t, value):
        self.t.append(t)
        self.values.append(value)

    def __len__(self):
        return len(self.t)

    def array(self, column=None):
        """(t, values) as arrays; column picks one entry of dict values (nan where absent)."""
        if column is None:
            return np.array(self.t), np.array(self.values, dtype=float)
        return np.array(self.t), np.array([number(v.get(column)) for v in self.values])


@dataclass(frozen=True)
class Event:
    t: float  # s on the bag's clock (not yet made relative)
    what: str
    detail: str = ''


@dataclass
class FlightLog:
    # values: {key: text} of the controller's status, with its level and message
    status: Stream = field(default_factory=Stream)
    parameters: dict = field(default_factory=dict)  # the controller's, as last published
    # (t, name, level, message, {key: text}) of every status in the diagnostics
    diagnostics: list = field(default_factory=list)
    imu: Stream = field(default_factory=Stream)  # values: None; the stamps only
    feet_commanded: Stream = field(default_factory=Stream)  # (left, right) foot pitch [rad]
    feet_measured: Stream = field(default_factory=Stream)
    thrust_commanded: Stream = field(default_factory=Stream)  # {fan: N}
    thrust_produced: Stream = field(default_factory=Stream)
    # stamp [ns] -> first arrival at the recorder (log time) [ns], of fan_commands and IMU
    commands_log_ns: dict = field(default_factory=dict)
    imu_log_ns: dict = field(default_factory=dict)
    height_truth: Stream = field(default_factory=Stream)  # base_link z [m]
    # bool; t from the log time (std_msgs/Bool has no stamp)
    emergency_stop: Stream = field(default_factory=Stream)
    t0: float = 0.0  # the bag's first IMU or status stamp

    @property
    def has_ground_truth(self):
        return len(self.height_truth) > 0

    def missing(self):
        """What this bag does not hold, and what the review does without it."""
        gaps = []
        if not self.has_ground_truth:
            gaps.append('no ground_truth/odom (a robot\'s bag): attitude from the IMU, height '
                        'from the controller\'s estimate, the height criteria not judged')
        if not len(self.status):
            gaps.append('no controller/status (a bag recorded before it existed): no timeline '
                        'of phases, no law contributions or saturation')
        if not self.parameters:
            gaps.append('no controller/parameters: the run\'s parameters are unknown')
        if not len(self.thrust_produced):
            gaps.append('no fan_states: produced thrust not shown')
        if not len(self.feet_measured):
            gaps.append('no joint_states: measured foot pitch not shown')
        if not any(name.startswith('odrive_bridge') for _, name, *_ in self.diagnostics):
            gaps.append('no odrive_bridge diagnostics (a sim bag): no CAN bus load')
        return gaps


def number(text):
    """A status or diagnostic value as a float (nan where it is none)."""
    try:
        return float(text)
    except (TypeError, ValueError):
        return math.nan


def _topic(connection_topic):
    """The contract's relative name of a recorded topic, or None."""
    name = connection_topic.lstrip('/')
    for topic in contract.RECORDED_TOPICS:
        if name == topic or name.endswith('/' + topic):
            return topic
    return None


def load_flight(bag_path):
    """Everything the review draws, from the bag at bag_path (directory or storage file)."""
    typestore = get_typestore(Stores.ROS2_JAZZY)
    log = FlightLog()
    with AnyReader([Path(bag_path)], default_typestore=typestore) as reader:
        topics = {c.id: _topic(c.topic) for c in reader.connections}
        connections = [c for c in reader.connections if topics[c.id]]
        for connection, log_ns, raw in reader.messages(connections=connections):
            _take(log, topics[connection.id], reader.deserialize(raw, connection.msgtype),
                  log_ns)
    starts = [s.t[0] for s in (log.imu, log.status) if len(s)]
    log.t0 = min(starts) if starts else 0.0
    return log


def _take_status(log, topic, msg, log_ns):
    for status in msg.status:
        values = {kv.key: kv.value for kv in status.values}
        values.update(level=LEVELS.get(status.level, str(status.level)), message=status.message)
        log.status.add(stamp_s(msg), values)


def _take_parameters(log, topic, msg, log_ns):
    for status in msg.status:
        log.parameters = {kv.key: kv.value for kv in status.values}


def _take_diagnostics(log, topic, msg, log_ns):
    for status in msg.status:
        log.diagnostics.append((stamp_s(msg), status.name,
                                LEVELS.get(status.level, str(status.level)), status.message,
                                {kv.key: kv.value for kv in status.values}))


def _take_imu(log, topic, msg, log_ns):
    stamp_ns = ns_from_time(msg.header.stamp)
    log.imu.add(stamp_ns * 1e-9, None)
    log.imu_log_ns.setdefault(stamp_ns, log_ns)


def _take_joints(log, topic, msg, log_ns):
    position = dict(zip(msg.name, msg.position))
    if all(f'{leg}_{joint}' in position for leg in contract.LEGS
           for joint in ('hip_pitch', 'knee', 'ankle_pitch')):
        stream = (log.feet_commanded if topic == contract.TOPIC_JOINT_COMMANDS
                  else log.feet_measured)
        stream.add(stamp_s(msg), tuple(foot_pitch(position, leg) for leg in contract.LEGS))


def _take_fans(log, topic, msg, log_ns):
    thrusts = dict(zip(msg.name, (float(e) for e in msg.effort)))
    if topic == contract.TOPIC_FAN_COMMANDS:
        log.thrust_commanded.add(stamp_s(msg), thrusts)
        log.commands_log_ns.setdefault(ns_from_time(msg.header.stamp), log_ns)
    else:
        log.thrust_produced.add(stamp_s(msg), thrusts)


def _take_truth(log, topic, msg, log_ns):
    log.height_truth.add(stamp_s(msg), msg.pose.pose.position.z)


def _take_emergency_stop(log, topic, msg, log_ns):
    log.emergency_stop.add(log_ns * 1e-9, bool(msg.data))


# what a review reads of each topic
_TAKERS = {
    contract.TOPIC_CONTROLLER_STATUS: _take_status,
    contract.TOPIC_CONTROLLER_PARAMETERS: _take_parameters,
    contract.TOPIC_DIAGNOSTICS: _take_diagnostics,
    contract.TOPIC_IMU: _take_imu,
    contract.TOPIC_JOINT_COMMANDS: _take_joints,
    contract.TOPIC_JOINT_STATES: _take_joints,
    contract.TOPIC_FAN_COMMANDS: _take_fans,
    contract.TOPIC_FAN_STATES: _take_fans,
    contract.TOPIC_GROUND_TRUTH: _take_truth,
    contract.TOPIC_EMERGENCY_STOP: _take_emergency_stop,
}


def _take(log, topic, msg, log_ns):
    taker = _TAKERS.get(topic)
    if taker is not None:
        taker(log, topic, msg, log_ns)


def timeline(log, ground_truth_liftoff_t=None):
    """Events in time order: every phase change of the controller (arm, takeoff, hover,
    landing, failsafe with its reason, e-stop, disarm with why), the flight's first fault
    (its trigger, the reason and the action taken) and each IMU gap ridden through, its
    liftoff and touchdown detections, the e-stop topic's presses and releases, and the
    ground-truth liftoff."""
    events = []
    previous = {}
    for t, values in zip(log.status.t, log.status.values):
        phase = values.get('phase')
        # a recording that starts disarmed has no disarm event
        if (phase != previous.get('phase') and phase in PHASE_EVENTS
                and (previous or phase != Phase.DISARMED.value)):
            detail = values.get('message', '')
            if phase == Phase.FAILSAFE.value:
                detail = values.get('failsafe_reason') or detail
            events.append(Event(t, PHASE_EVENTS[phase], detail))
        trigger = values.get('fault_trigger', '')
        if trigger and trigger != previous.get('fault_trigger', ''):
            action = values.get('failsafe_action') or 'ride_through'
            reason = values.get('failsafe_reason') or 'IMU gap'
            events.append(Event(t, 'fault', f'{trigger}: {reason} -> {action}'))
        for key, what in (('airborne', 'liftoff (controller)'),
                          ('touched_down', 'touchdown (controller)'),
                          ('riding_through', 'IMU gap ridden through')):
            if values.get(key) == 'True' and previous.get(key) != 'True':
                events.append(Event(t, what))
        previous = values
    last = None
    for t, pressed in zip(log.emergency_stop.t, log.emergency_stop.values):
        if pressed != last:
            events.append(Event(t, 'e-stop pressed' if pressed else 'e-stop released'))
        last = pressed
    if ground_truth_liftoff_t is not None:
        events.append(Event(ground_truth_liftoff_t, 'liftoff (ground truth)'))
    return sorted(events, key=lambda e: e.t)


def saturation(log):
    """({actuator or law: fraction of flight time saturated}, flight time [s]). Flight time
    is the time the controller held itself airborne; each status sample counts until the
    next one."""
    t = np.array(log.status.t)
    if len(t) < 2:
        return {}, 0.0
    values = log.status.values
    dt = np.diff(t)
    flying = np.array([v.get('airborne') == 'True' and v.get('phase') in AIRBORNE_PHASES
                       for v in values[:-1]])
    flight_s = float(dt[flying].sum())
    keys = [k for k in values[0] if k.endswith(SATURATED_SUFFIX)]
    fractions = {}
    for key in keys:
        saturated = np.array([v.get(key) == 'True' for v in values[:-1]])
        fractions[key[:-len(SATURATED_SUFFIX)]] = (
            float(dt[flying & saturated].sum()) / flight_s if flight_s else 0.0)
    return fractions, flight_s


def problems(log):
    """Every WARN, ERROR or STALE diagnostic as (first t, name, level, message, repeats):
    a status that stays the same is one row, and the statuses of one node that report the
    same at the same time (ten axes without a heartbeat) are one row naming them all."""
    merged: dict = {}
    for t, name, level, message, repeats in _problem_runs(log):
        node, _, part = name.partition(': ')
        key = (t, node, level, message, repeats)
        merged.setdefault(key, []).append(part)
    return [(t, f'{node}: {", ".join(parts)}' if all(parts) else node, level, message, repeats)
            for (t, node, level, message, repeats), parts in merged.items()]


def _problem_runs(log):
    rows, open_rows = [], {}
    for t, name, level, message, _ in log.diagnostics:
        if level == 'OK':
            open_rows.pop(name, None)
            continue
        row = open_rows.get(name)
        if row is not None and row[2:4] == [level, message]:
            row[4] += 1
            continue
        row = [t, name, level, message, 1]
        open_rows[name] = row
        rows.append(row)
    return [tuple(r) for r in sorted(rows, key=lambda r: r[0])]


def imu_gaps(log):
    """((t, gap) between consecutive IMU stamps, (t, gap) between their arrivals at the
    recorder), each [s], each t from its own first sample; a lockstep resend counts once."""
    stamps = np.array(sorted(set(log.imu.t)))
    arrivals = np.array(sorted(log.imu_log_ns.values()), dtype=float) * 1e-9
    return tuple((t[1:] - t[0], np.diff(t)) if len(t) > 1 else (np.zeros(0), np.zeros(0))
                 for t in (stamps, arrivals))


def command_latency_s(log):
    """(IMU stamp [s], arrival of the fan_commands answering it minus the sample's own
    arrival at the recorder [s]) for every answered sample: the controller's latency as
    the recorder saw it, on the recorder's clock."""
    rows = sorted((stamp, log.commands_log_ns[stamp] - arrived)
                  for stamp, arrived in log.imu_log_ns.items() if stamp in log.commands_log_ns)
    return (np.array([r[0] * 1e-9 for r in rows]), np.array([r[1] * 1e-9 for r in rows]))


def diagnostic_series(log, name_prefix, key):
    """(t, value) of one diagnostic key of the statuses whose name starts with name_prefix,
    summed over those statuses at each report (the recorder reports one per topic)."""
    by_t: dict = {}
    for t, name, _, _, values in log.diagnostics:
        if name.startswith(name_prefix) and key in values:
            by_t[t] = by_t.get(t, 0.0) + number(values[key])
    times = sorted(by_t)
    return np.array(times), np.array([by_t[t] for t in times])


def first_failsafe(events) -> Event | None:
    return next((e for e in events if e.what == 'failsafe'), None)
