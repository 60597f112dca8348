"""`colcon build` (colcon from PyPI) into a temporary folder, then every executable
resolved the way `ros2 run jethr2_control <exe>` resolves it: the ament index over
AMENT_PREFIX_PATH gives the prefix, the executable is <prefix>/lib/jethr2_control/<exe>."""
import os
import subprocess
import sys
from pathlib import Path

import pytest
import rclpy

from processes import stop

pytestmark = pytest.mark.slow  # processes of many seconds: `pytest -m "not slow"` skips them

REPO = Path(__file__).resolve().parents[1]
NODES = {'tvc_controller': [], 'sim_plant': [], 'trial_recorder': ['-p', 'output:={tmp}/bag'],
         'imu_driver': ['-p', 'port:={tmp}/no-such-port'],
         'range_driver': ['-p', 'port:={tmp}/no-such-port'],
         'odrive_bridge': ['-p', 'can_interface:=virtual', '-p', 'can_channel:=colcon-test'],
         'fan_bridge': ['-p', 'port:={tmp}/no-such-port'],
         'hil_plant': ['-p', 'ins550_link:={tmp}/ins550', '-p', 'maestro_link:={tmp}/maestro',
                       '-p', 'tfmini_link:={tmp}/tfmini', '-p', 'slcan_link:={tmp}/can0'],
         'hardware_stack': ['-p', 'port:={tmp}/no-such-port', '-p', 'can_interface:=virtual',
                            '-p', 'odrive_bridge:can_channel:=colcon-test-stack']}
IN_GRAPH_AS = {'hardware_stack': 'tvc_controller'}  # the graph names a composition's nodes
TOOLS = {name: ['--help'] for name in (
    'takeoff_trial', 'torque_bounds', 'bag_recover', 'analyze_trial', 'review_trial', 'paper_experiment',
    'trial_campaign', 'estop', 'preflight', 'operator')}


@pytest.fixture(scope='module')
def install(tmp_path_factory):
    base = tmp_path_factory.mktemp('colcon')
    colcon = Path(sys.executable).parent / 'colcon'
    subprocess.run(
        [str(colcon), '--log-base', str(base / 'log'), 'build', '--base-paths', str(REPO),
         '--build-base', str(base / 'build'), '--install-base', str(base / 'install')],
        cwd=base, check=True, capture_output=True, timeout=300)
    prefix = base / 'install' / 'jethr2_control'
    site = next(prefix.glob('lib/python3*/site-packages'))
    env = {**os.environ, 'AMENT_PREFIX_PATH': str(prefix),
           'PYTHONPATH': os.pathsep.join([str(site), os.environ.get('PYTHONPATH', '')])}
    return prefix, env


def ros2run_resolve(package, executable, env):
    """What ros2run does, with ament_index_python, in the given environment."""
    code = ('import sys; from ament_index_python.packages import get_package_prefix; '
            f'print(get_package_prefix({package!r}))')
    prefix = subprocess.run([sys.executable, '-c', code], env=env, check=True,
                            capture_output=True, text=True).stdout.strip()
    return Path(prefix) / 'lib' / package / executable


def test_install_layout(install):
    prefix, env = install
    assert (prefix / 'share/ament_index/resource_index/packages/jethr2_control').is_file()
    assert (prefix / 'share/jethr2_control/package.xml').is_file()
    assert (prefix / 'share/jethr2_control/urdf/jethr2.urdf').is_file()
    for config in ('postures.yaml', 'joints.yaml', 'fans.yaml', 'tvc_controller.yaml',
                   'sim_plant.yaml', 'imu_driver.yaml', 'odrive_bridge.yaml', 'fan_bridge.yaml',
                   'trial_recorder.yaml', 'hil_plant.yaml'):
        assert (prefix / 'share/jethr2_control/config' / config).is_file(), config
    installed = {p.name for p in (prefix / 'lib/jethr2_control').iterdir()}
    assert installed == set(NODES) | set(TOOLS)
    share = subprocess.run(
        [sys.executable, '-c', 'from jethr2_msgs_py import resources; print(resources.share_dir())'],
        env=env, check=True, capture_output=True, text=True).stdout.strip()
    assert Path(share) == prefix / 'share/jethr2_control'


@pytest.mark.parametrize('tool', TOOLS)
def test_tools_resolve_and_run(install, tool):
    _, env = install
    exe = ros2run_resolve('jethr2_control', tool, env)
    assert os.access(exe, os.X_OK)
    result = subprocess.run([str(exe), *TOOLS[tool]], env=env, capture_output=True, text=True,
                            timeout=60)
    assert result.returncode == 0 and 'usage' in result.stdout


@pytest.mark.parametrize('node', NODES)
def test_nodes_resolve_start_and_stop(install, node, ros_context, spinner, tmp_path):
    _, env = install
    env = {**env, 'ROS_DOMAIN_ID': os.environ['ROS_DOMAIN_ID']}  # this test's own domain
    exe = ros2run_resolve('jethr2_control', node, env)
    assert os.access(exe, os.X_OK)
    args = [a.format(tmp=tmp_path) for a in NODES[node]]
    process = subprocess.Popen([str(exe), '--ros-args', *args], env=env,
                               stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        probe = spinner.add(rclpy.create_node('probe', context=ros_context))
        name = IN_GRAPH_AS.get(node, node)
        spinner.until(lambda: name in probe.get_node_names() or process.poll() is not None,
                      60.0, f'{name} in the graph')
        assert process.poll() is None, process.stdout.read()
    finally:
        output = stop(process)
    assert process.returncode == 0, output
