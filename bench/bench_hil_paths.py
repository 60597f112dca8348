"""What the hardware stack's codecs and bridge logic change in a flight, without its timing.

The offline loop (no ROS, lockstep) flies issue 14's trial (seed 7, pitch_yaw, the paper
mission, 4 s) as the sim does, then with each piece that lies between the plant and the
controller in HIL put in its path, alone and together:
- the INS550: each IMU sample as the emulator's frame, parsed and converted by the driver's
  codec with the driver's defaults (its 0.01 deg and 0.01 deg/s steps);
- fan_bridge and the Maestro: each thrust as fan_bridge turns it into a pulse (its FanSafety
  with the node's defaults: each curve's maximum thrust, the 200 N/s slew), sent as Set
  Target bytes to the Maestro emulator (quarter microseconds) and turned back into thrust
  by the inverse curves as hil_plant does;
- 8 ms more IMU latency in the plant (the HIL chain's hops, as a steady delay).
What is left between these rows and a HIL trial's metrics is the real-time part: when the
samples and commands arrive. Run: ./tasks bench hil_paths (figures: README, issue 14)."""
from jethr2_hw.fans import maestro
from jethr2_hw.fans import node as fan_bridge
from jethr2_hw.fans.safety import FanPhase, FanSafety
from jethr2_hw.fans.thrust_curve import load_curves
from jethr2_hw.ins550 import node as imu_driver
from jethr2_hw.ins550 import protocol
from jethr2_msgs_py import contract, resources
from jethr2_msgs_py.params import defaults
from jethr2_sim.emulators.hil import ins_state, thrust_of_pulse
from jethr2_sim.emulators.ins550 import Ins550Emulator
from jethr2_sim.emulators.maestro import MaestroEmulator
from jethr2_trials.analysis import compute_metrics, standing_time_s
from jethr2_trials.offline import fly

DURATION_S = 4.0
SEED = 7
CONTROL = {'mission': 'paper'}
KEYS = ('liftoff_time_s', 'height_at_liftoff_plus_2s_m', 'roll_abs_max_within_2s_deg',
        'pitch_abs_max_within_2s_deg', 'yaw_abs_max_within_2s_deg')


class Discard:
    def write(self, data):
        return len(data)


def ins550_path():
    driver = defaults(imu_driver.PARAMETERS)
    emulator = Ins550Emulator(Discard(), frame_length=driver['frame_length'])
    polled = protocol.PolledFields()

    def through(sample):
        emulator.trajectory = lambda t: ins_state(sample)
        frame = protocol.decode(emulator.frame(emulator.index), driver['byte_order'])
        emulator.index += 1
        polled.update(frame)
        return protocol.to_imu_sample(
            frame, sample.stamp_ns, polled, driver['orientation_stddev'],
            driver['angular_velocity_stddev'], driver['linear_acceleration_stddev'])
    return through


def maestro_path(slew=True):
    bridge = defaults(fan_bridge.PARAMETERS)
    curves = load_curves(resources.config_path(bridge['calibration_file']), contract.FAN_NAMES)
    safety = FanSafety(curves, bridge['pwm_min_us'], bridge['pwm_max_us'],
                       bridge['command_timeout'], bridge['failsafe_ramp_n_per_s'],
                       bridge['slew_limit_n_per_s'] if slew else 1e9)
    board = MaestroEmulator(Discard())
    channels = {fan: i for i, fan in enumerate(contract.FAN_NAMES)}

    def through(thrusts, time_ns):
        now = time_ns * 1e-9
        if safety.phase != FanPhase.ARMED:
            safety.arm(True, now)
        safety.command(thrusts, now)
        for fan, (_, pulse) in safety.step(now).items():
            board.feed(maestro.set_target(channels[fan], pulse))
        return {fan: thrust_of_pulse(curve, board.pulse_us(channels[fan]))
                for fan, curve in curves.items()}
    return through


def flight(plant=None, imu_path=None, fan_path=None):
    trial = fly('pitch_yaw', standing_time_s(CONTROL) + DURATION_S, seed=SEED, plant=plant,
                control=CONTROL, standing_s=0.0, imu_path=imu_path, fan_path=fan_path)
    return compute_metrics(trial.recording(), DURATION_S)


def main():
    rows = (
        ('as the sim', {}),
        ('+ INS550 frames', {'imu_path': ins550_path()}),
        ('+ fan_bridge without its slew limit', {'fan_path': maestro_path(slew=False)}),
        ('+ fan_bridge', {'fan_path': maestro_path()}),
        ('+ INS550 frames and fan_bridge', {'imu_path': ins550_path(), 'fan_path': maestro_path()}),
        ('+ 8 ms more IMU latency', {'plant': {'imu_latency_s': 0.012}}),
    )
    print(f'offline, seed {SEED}, pitch_yaw, paper mission, {DURATION_S:g} s: liftoff [s], '
          'height 2 s after it [m], max |roll| / |pitch| / |yaw| in those 2 s [deg]')
    for label, path in rows:
        m = flight(**path)
        print(f'{label:36s} {m[KEYS[0]]:.2f} s  {m[KEYS[1]]:.2f} m  '
              f'{m[KEYS[2]]:.2f} / {m[KEYS[3]]:.2f} / {m[KEYS[4]]:.2f} deg')


if __name__ == '__main__':
    main()
