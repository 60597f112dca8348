"""Plant speed: JetHR2Physics free-running (no ROS), and the real-time factor of a
lockstep takeoff_trial (plant, controller and recorder as processes over ROS 2).

Run: ./tasks bench plant (figures: bench/README.md)."""
import os
import tempfile
import time

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'

from jethr2_msgs_py import contract, resources  # noqa: E402
from jethr2_msgs_py.robot_model import load_postures  # noqa: E402
from jethr2_sim.physics import JetHR2Physics  # noqa: E402
from jethr2_trials.takeoff_trial import run_trial  # noqa: E402

FREE_RUN_S = 10.0
TRIAL_S = 3.0


def free_running():
    postures, _ = load_postures(resources.config_path('postures.yaml'))
    physics = JetHR2Physics(resources.urdf_path(), postures['P1'].joint_positions)
    physics.set_fan_commands({name: 30.0 for name in contract.FAN_NAMES})
    samples = round(FREE_RUN_S * physics.config.imu_rate_hz)
    start = time.perf_counter()
    for _ in range(samples):
        physics.step()
    wall = time.perf_counter() - start
    physics.close()
    steps = samples * physics.substeps
    print(f'plant free-running: {steps / wall:.0f} physics steps/s '
          f'({physics.config.physics_rate_hz:.0f} Hz physics), {samples / wall:.0f} IMU samples/s, '
          f'real-time factor {FREE_RUN_S / wall:.2f}')


def lockstep_trial():
    with tempfile.TemporaryDirectory() as out:
        metrics, _ = run_trial('pitch_yaw', TRIAL_S, os.path.join(out, 'trial'))
    print(f'lockstep takeoff_trial ({TRIAL_S} s sim, 3 processes over ROS 2): '
          f'real-time factor {metrics["real_time_factor"]:.2f}')


if __name__ == '__main__':
    free_running()
    lockstep_trial()
