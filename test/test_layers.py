"""Pure logic stays pure: the control law, the force model, physics, analysis, the device
codecs, links and bookkeeping of the bridges import neither rclpy nor any message package, so they run in a notebook or a plain test."""
import subprocess
import sys

PURE_MODULES = [
    'jethr2_msgs_py.contract', 'jethr2_msgs_py.samples', 'jethr2_msgs_py.rotations',
    'jethr2_msgs_py.params', 'jethr2_msgs_py.robot_model', 'jethr2_control.attitude',
    'jethr2_control.takeoff', 'jethr2_control.controller', 'jethr2_trials.analysis',
    'jethr2_control.model', 'jethr2_sim.physics', 'jethr2_sim.pacing', 'jethr2_trials.offline',
    'jethr2_hw.links', 'jethr2_hw.ins550.protocol', 'jethr2_hw.odrive.cansimple',
    'jethr2_hw.odrive.joints', 'jethr2_hw.odrive.axes', 'jethr2_hw.fans.thrust_curve',
    'jethr2_hw.fans.safety', 'jethr2_hw.fans.maestro',
]


def test_pure_modules_import_no_ros():
    code = ('import sys\n'
            f'for name in {PURE_MODULES!r}: __import__(name)\n'
            "ros = sorted(m for m in sys.modules if m.split('.')[0] in "
            "('rclpy', 'sensor_msgs', 'std_msgs', 'nav_msgs', 'geometry_msgs', 'builtin_interfaces'))\n"
            'print(ros)\n')
    result = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, check=True)
    assert result.stdout.strip() == '[]'

