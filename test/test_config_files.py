"""config/<node>.yaml: a ROS 2 parameter file per node holding every parameter at its
default, and a node started with such a file (edited) takes its values."""
import pytest
import rclpy
import yaml
from rclpy.context import Context

from jethr2_control.config import PARAMETERS as CONTROLLER
from jethr2_control.tvc_node import TvcControllerNode
from jethr2_hw.fans.node import PARAMETERS as FAN_BRIDGE
from jethr2_hw.ins550.node import PARAMETERS as IMU_DRIVER
from jethr2_hw.odrive.node import PARAMETERS as ODRIVE_BRIDGE
from jethr2_hw.tfmini.node import PARAMETERS as RANGE_DRIVER
from jethr2_msgs_py import resources
from jethr2_msgs_py.params import SCHEDULING_PARAMETERS
from jethr2_sim.hil_node import BENCH_PARAMETERS, HAND_TILT
from jethr2_sim.hil_node import NODE_PARAMETERS as HIL_PLANT
from jethr2_sim.plant_node import NODE_PARAMETERS, PLANT_PARAMETERS
from jethr2_trials.recorder import PARAMETERS as RECORDER

NODES = {'tvc_controller': CONTROLLER, 'trial_recorder': RECORDER, 'imu_driver': IMU_DRIVER,
         'odrive_bridge': ODRIVE_BRIDGE, 'fan_bridge': FAN_BRIDGE, 'range_driver': RANGE_DRIVER,
         'sim_plant': NODE_PARAMETERS + PLANT_PARAMETERS,
         'hil_plant': (*HIL_PLANT, *BENCH_PARAMETERS, HAND_TILT, *PLANT_PARAMETERS)}


def parameters_in(path, node):
    return yaml.safe_load(path.read_text())[node]['ros__parameters']


@pytest.mark.parametrize('node', NODES)
def test_the_file_holds_every_parameter_at_its_default(node):
    values = parameters_in(resources.config_path(f'{node}.yaml'), node)
    specs = NODES[node] + SCHEDULING_PARAMETERS  # every node has these (LeanNode)
    defaults = {spec.name: list(spec.default) if isinstance(spec.default, tuple) else spec.default
                for spec in specs}
    assert values == defaults
    for spec in specs:
        assert spec.check(values[spec.name]) is None


def test_a_node_takes_the_values_of_its_parameter_file(tmp_path):
    data = yaml.safe_load(resources.config_path('tvc_controller.yaml').read_text())
    data['tvc_controller']['ros__parameters'].update(pitch_kp=4.0, posture='P2')
    edited = tmp_path / 'my_tvc_controller.yaml'
    edited.write_text(yaml.safe_dump(data))
    context = Context()
    rclpy.init(args=['--ros-args', '--params-file', str(edited)], context=context)
    try:
        node = TvcControllerNode(context=context)
        assert node.get_parameter('pitch_kp').value == 4.0
        assert node.controller.config.posture == 'P2'
        node.destroy_node()
    finally:
        context.try_shutdown()
