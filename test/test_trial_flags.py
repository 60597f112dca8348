"""takeoff_trial's NAME=VALUE flags, without flying: each value checked against its node's
parameter, and a parameter with a flag of its own refused, not passed twice."""
import pytest

from jethr2_trials import takeoff_trial
from jethr2_trials.stacks import HIL_PLANT_REALTIME_PRIORITY, HilStack


@pytest.fixture
def flown(monkeypatch):
    """What main() would fly with, instead of flying."""
    calls = []

    def run_trial(*args, **kwargs):
        calls.append(kwargs)
        raise takeoff_trial.TrialError('not flown here')
    monkeypatch.setattr(takeoff_trial, 'run_trial', run_trial)
    return calls


def test_parameters_reach_the_trial_checked_and_typed(flown):
    assert takeoff_trial.main([
        '--plant-param', 'imu_dropout_start_s=1.5', '--plant-param', 'com_offset_m=[0.01, 0, 0]',
        '--controller-param', 'imu_timeout_periods=25']) == 1
    assert flown[0]['plant_parameters'] == {'imu_dropout_start_s': 1.5,
                                            'com_offset_m': [0.01, 0.0, 0.0]}
    assert flown[0]['controller_parameters'] == {'imu_timeout_periods': 25.0}


@pytest.mark.parametrize('flag, item, message', [
    ('--plant-param', 'seed=3', 'seed is set with --seed'),
    ('--plant-param', 'build=paper', 'build is set with --build'),
    ('--controller-param', 'posture=P2', 'posture is set with --posture'),
    ('--controller-param', 'enable_yaw_control=false', 'is set with --condition'),
    ('--plant-param', 'no_such_thing=1', "sim_plant has no parameter 'no_such_thing'"),
    ('--plant-param', 'imu_dropout_duration_s=-1', 'imu_dropout_duration_s'),
])
def test_a_bad_or_doubled_parameter_is_a_usage_error(flown, capsys, flag, item, message):
    with pytest.raises(SystemExit) as stop:
        takeoff_trial.main([flag, item])
    assert stop.value.code == 2 and message in capsys.readouterr().err
    assert flown == []


def test_the_scheduling_parameters_are_flags_too(flown):
    assert takeoff_trial.main([
        '--backend', 'hil', '--plant-param', 'realtime_priority=0',
        '--controller-param', 'cpu_affinity_mask=2']) == 1
    assert flown[0]['plant_parameters'] == {'realtime_priority': 0}
    assert flown[0]['controller_parameters'] == {'cpu_affinity_mask': 2}


@pytest.mark.parametrize('backend, given, expected', [
    ('hil', {}, HIL_PLANT_REALTIME_PRIORITY),
    ('hil', {'realtime_priority': 0}, 0),
    ('sim', {}, None),
])
def test_a_hil_plant_runs_at_a_realtime_priority_unless_told_not_to(
        monkeypatch, tmp_path, backend, given, expected):
    """The simulated world must keep the wall clock while the stack under test loads the
    machine; a sim plant keeps the normal scheduler."""
    started = []

    class Stop(Exception):
        pass

    def start(self, name, module, args):
        started.append((name, args))
        raise Stop
    monkeypatch.setattr(takeoff_trial.Processes, 'start', start)
    monkeypatch.setattr(takeoff_trial, 'TrialClient', lambda domain: None)
    with pytest.raises(Stop):
        takeoff_trial.run_trial(out_dir=tmp_path / 'trial', backend=backend,
                                plant_parameters=given)
    name, args = started[0]
    assert name.endswith('plant')
    priority = [a for a in args if a.startswith('realtime_priority:=')]
    assert priority == ([] if expected is None else [f'realtime_priority:={expected}'])


def test_the_stack_priority_reaches_every_node_of_the_hardware_stack(monkeypatch, tmp_path):
    """--stack-priority: the robot's scheduling for the five nodes of the stack, the plant
    keeping its own; a controller parameter given explicitly still wins."""
    started = {}

    def start(self, name, module, args):
        started[name] = args
    monkeypatch.setattr(takeoff_trial.Processes, 'start', start)

    class Client:
        def wait_for(self, *args):
            pass  # for the plant's devices
    HilStack(stack_priority=30).start(takeoff_trial.Processes(tmp_path, {}), Client(), tmp_path,
                                      {'realtime_priority': 10}, {'realtime_priority': 5})
    priority = {name: [a for a in args if a.startswith('realtime_priority:=')]
                for name, args in started.items()}
    assert priority == {'hil_plant': ['realtime_priority:=10'],
                        'imu_driver': ['realtime_priority:=30'],
                        'range_driver': ['realtime_priority:=30'],
                        'odrive_bridge': ['realtime_priority:=30'],
                        'fan_bridge': ['realtime_priority:=30'],
                        'tvc_controller': ['realtime_priority:=5']}


def test_the_stack_priority_is_for_hil_and_within_range(flown, capsys):
    for argv, message in ((['--stack-priority', '20'], 'is for --backend hil'),
                          (['--backend', 'hil', '--stack-priority', '100'], '0-99')):
        with pytest.raises(SystemExit):
            takeoff_trial.main(argv)
        assert message in capsys.readouterr().err
    assert takeoff_trial.main(['--backend', 'hil', '--stack-priority', '20']) == 1
    assert flown[0]['stack_priority'] == 20
