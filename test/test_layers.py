"""The layers the folder names promise, and pure logic that stays pure.

- jethr2_msgs_py is the ground: it imports no other project package.
- jethr2_hw and jethr2_control stand side by side on it and import nothing of each other.
- jethr2_sim stands on the ground; its emulators may use jethr2_hw's codecs (never a node).
- jethr2_trials is on top and may use everything below it; jethr2_ops (what runs beside
  the real robot: estop, and the operator's tools) stands on all of them.
A module path in a string (a process started with `python -m jethr2_sim.plant_node`)
counts as an import: it is a dependency all the same.

The control law, the force model, physics, pacing, analysis, the device codecs, links and
bookkeeping of the bridges import neither rclpy nor any message package, so they run in a
notebook or a plain test."""
import ast
import configparser
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ('jethr2_msgs_py', 'jethr2_hw', 'jethr2_control', 'jethr2_sim', 'jethr2_trials',
            'jethr2_ops')
MAY_IMPORT = {
    'jethr2_msgs_py': {'jethr2_msgs_py'},
    'jethr2_hw': {'jethr2_msgs_py', 'jethr2_hw'},
    'jethr2_control': {'jethr2_msgs_py', 'jethr2_control'},
    'jethr2_sim': {'jethr2_msgs_py', 'jethr2_sim', 'jethr2_hw'},
    'jethr2_trials': set(PACKAGES) - {'jethr2_ops'},
    'jethr2_ops': set(PACKAGES),
}
MODULE_STRING = re.compile(r'^jethr2_[a-z0-9_]+(\.[a-z0-9_]+)+$')  # 'jethr2_control' alone is the ROS package



def module_roles():
    """The registry of module roles in setup.cfg: (pure, mutated) as module names."""
    config = configparser.ConfigParser()
    config.read(ROOT / 'setup.cfg')

    def names(section, key):
        return ['.'.join(Path(p).with_suffix('').parts) for p in config[section][key].split()]
    return names('jethr2_module_roles', 'pure'), names('mutmut', 'only_mutate')


PURE_MODULES, MUTATED_MODULES = module_roles()


def dependencies(source):
    """Project modules that a module's source imports or names in a string."""
    found = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found.update(f'{node.module}.{alias.name}' for alias in node.names)
        elif (isinstance(node, ast.Constant) and isinstance(node.value, str)
              and MODULE_STRING.match(node.value)):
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



def test_every_mutated_module_is_a_pure_one_and_every_registered_file_exists():
    assert set(MUTATED_MODULES) <= set(PURE_MODULES)
    missing = [m for m in PURE_MODULES if not (ROOT / Path(*m.split('.'))).with_suffix('.py').is_file()]
    assert missing == []


def module_of(path, root):
    parts = path.relative_to(root).with_suffix('').parts
    return '.'.join(parts[:-1] if parts[-1] == '__init__' else parts)


def import_graph(root):
    """{module: the project modules it imports}, at module level or inside functions (an
    import inside a function that closes a cycle is a cycle all the same)."""
    files = {module_of(path, root): path for package in PACKAGES
             for path in (root / package).rglob('*.py')}
    graph = {}
    for module, path in files.items():
        targets = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                names = [f'{node.module}.{alias.name}' for alias in node.names]
            else:
                continue
            for name in names:
                while name and name not in files:  # an attribute of a module, not a module
                    name = name.rpartition('.')[0]
                if name and name != module:
                    targets.add(name)
        graph[module] = targets
    return graph


def cycles(graph):
    """Every strongly connected group of more than one module (Tarjan), sorted."""
    index, low, stack, on_stack, found = {}, {}, [], set(), []

    def visit(node):
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for target in graph.get(node, ()):
            if target not in index:
                visit(target)
                low[node] = min(low[node], low[target])
            elif target in on_stack:
                low[node] = min(low[node], index[target])
        if low[node] == index[node]:
            group = set()
            while True:
                member = stack.pop()
                on_stack.discard(member)
                group.add(member)
                if member == node:
                    break
            if len(group) > 1:
                found.append(sorted(group))
    for node in sorted(graph):
        if node not in index:
            visit(node)
    return sorted(found)


def test_no_import_cycle_anywhere():
    assert cycles(import_graph(ROOT)) == []


def test_an_import_cycle_is_found_also_through_an_import_inside_a_function(tmp_path):
    package = tmp_path / 'jethr2_trials'
    package.mkdir()
    (package / '__init__.py').write_text('')
    (package / 'campaign.py').write_text('from jethr2_trials.report import write\n')
    (package / 'report.py').write_text('def write():\n    from jethr2_trials import review\n')
    (package / 'review.py').write_text('from jethr2_trials.campaign import run\n')
    (package / 'alone.py').write_text('import jethr2_trials.campaign\n')
    assert cycles(import_graph(tmp_path)) == [
        ['jethr2_trials.campaign', 'jethr2_trials.report', 'jethr2_trials.review']]
