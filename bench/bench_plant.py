"""Plant speed: JetHR2Physics free-running (no ROS). The real-time factor of a lockstep
takeoff_trial is bench_latency's (its part lockstep).

Run: ./tasks bench plant (figures: bench/README.md)."""
import time

from jethr2_msgs_py import contract, resources
from jethr2_msgs_py.robot_model import load_postures
from jethr2_sim.physics import JetHR2Physics

FREE_RUN_S = 10.0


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


if __name__ == '__main__':
    free_running()
