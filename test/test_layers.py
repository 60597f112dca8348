"""The layers the folder names promise, and pure logic that stays pure.

- jethr2_msgs_py is the ground: it imports no other project package.
- jethr2_hw and jethr2_control stand side by side on it and import nothing of each other.
- jethr2_sim stands on the ground; its emulators may use jethr2_hw's codecs (never a node).
- jethr2_trials is on top and may use everything.
A module path in a string (a process started with `python -m jethr2_sim.plant_node`)
counts as an import: it is a dependency all the same.

The control law, the force model, physics, pacing, analysis, the device codecs, links and
bookkeeping of the bridges import neither rclpy nor any message package, so they run in a
notebook or a plain test."""
import ast
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ('jethr2_msgs_py', 'jethr2_hw', 'jethr2_control', 'jethr2_sim', 'jethr2_trials')
MAY_IMPORT = {
    'jethr2_msgs_py': {'jethr2_msgs_py'},
    'jethr2_hw': {'jethr2_msgs_py', 'jethr2_hw'},
    'jethr2_control': {'jethr2_msgs_py', 'jethr2_control'},
    'jethr2_sim': {'jethr2_msgs_py', 'jethr2_sim', 'jethr2_hw'},
    'jethr2_trials': set(PACKAGES),
}
MODULE_STRING = re.compile(r'^jethr2_[a-z0-9_]+(\.[a-z0-9_]+)+$')  # 'jethr2_control' alone is the ROS package

PURE_MODULES = [
    'jethr2_msgs_py.contract', 'jethr2_msgs_py.samples', 'jethr2_msgs_py.rotations',
    'jethr2_msgs_py.params', 'jethr2_msgs_py.robot_model', 'jethr2_control.attitude',
    'jethr2_control.takeoff', 'jethr2_control.controller', 'jethr2_trials.analysis',
    'jethr2_control.model', 'jethr2_sim.physics', 'jethr2_sim.pacing', 'jethr2_trials.offline',
    'jethr2_hw.links', 'jethr2_hw.ins550.protocol', 'jethr2_hw.odrive.cansimple',
    'jethr2_hw.odrive.joints', 'jethr2_hw.odrive.axes', 'jethr2_hw.fans.thrust_curve',
    'jethr2_hw.fans.safety', 'jethr2_hw.fans.maestro', 'jethr2_hw.tfmini.protocol',
]


def dependencies(source):
    """Project modules that a module's source imports or names in a string."""
    found = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found.update(f'{node.module}.{alias.name}' for alias in node.names)
        elif isinstance(node, ast.Constant) and isinstance(node.value, str):
            if MODULE_STRING.match(node.value):
                found.add(node.value)
    return {name for name in found if name.split('.')[0] in PACKAGES}


def violations(root):
    """'module -> dependency' for every import that goes against the layers."""
    wrong = []
    for package in PACKAGES:
        for path in sorted((root / package).rglob('*.py')):
            module = '.'.join(path.relative_to(root).with_suffix('').parts)
            for dependency in sorted(dependencies(path.read_text())):
                target = dependency.split('.')[0]
                allowed = target in MAY_IMPORT[package]
                if package == 'jethr2_sim' and target == 'jethr2_hw':
                    # emulators speak the devices' protocols; the rest of the sim uses none
                    allowed = (module.startswith('jethr2_sim.emulators.')
                               and 'node' not in dependency.split('.'))
                if not allowed:
                    wrong.append(f'{module} -> {dependency}')
    return wrong


def test_every_package_imports_only_the_layers_below_it():
    assert violations(ROOT) == []


def test_a_wrong_import_is_found(tmp_path):
    cases = {
        'jethr2_hw/fans/node.py': 'from jethr2_control.params import ParamSpec\n',
        'jethr2_control/tvc_node.py': 'import jethr2_hw.links\n',
        'jethr2_msgs_py/convert.py': 'from jethr2_sim import physics\n',
        'jethr2_sim/physics.py': 'from jethr2_hw.odrive import cansimple\n',
        'jethr2_sim/emulators/odrive.py': 'from jethr2_hw.odrive.node import OdriveBridge\n',
        'jethr2_control/runner.py': "MODULE = 'jethr2_sim.plant_node'\n",
    }
    for relative, source in cases.items():
        path = tmp_path / relative
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(source)
    allowed = {'jethr2_sim/emulators/ins550.py': 'from jethr2_hw.ins550 import protocol\n',
               'jethr2_trials/trial.py': "NODE = 'jethr2_sim.plant_node'\n"}
    for relative, source in allowed.items():
        (tmp_path / relative).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / relative).write_text(source)
    assert violations(tmp_path) == [
        'jethr2_msgs_py.convert -> jethr2_sim.physics',
        'jethr2_hw.fans.node -> jethr2_control.params.ParamSpec',
        'jethr2_control.runner -> jethr2_sim.plant_node',
        'jethr2_control.tvc_node -> jethr2_hw.links',
        'jethr2_sim.emulators.odrive -> jethr2_hw.odrive.node.OdriveBridge',
        'jethr2_sim.physics -> jethr2_hw.odrive.cansimple',
    ]


def test_pure_modules_import_no_ros():
    code = ('import sys\n'
            f'for name in {PURE_MODULES!r}: __import__(name)\n'
            "ros = sorted(m for m in sys.modules if m.split('.')[0] in "
            "('rclpy', 'sensor_msgs', 'std_msgs', 'nav_msgs', 'geometry_msgs', 'builtin_interfaces'))\n"
            'print(ros)\n')
    result = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, check=True)
    assert result.stdout.strip() == '[]'
