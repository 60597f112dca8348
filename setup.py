from glob import glob

from setuptools import find_packages, setup

PACKAGE = 'jethr2_control'

# Every node and tool, as `ros2 run jethr2_control <name>` finds it.
EXECUTABLES = {
    'tvc_controller': 'jethr2_control.tvc_node:main',
    'sim_plant': 'jethr2_sim.plant_node:main',
    'hil_plant': 'jethr2_sim.hil_node:main',
    'imu_driver': 'jethr2_hw.ins550.node:main',
    'range_driver': 'jethr2_hw.tfmini.node:main',
    'odrive_bridge': 'jethr2_hw.odrive.node:main',
    'fan_bridge': 'jethr2_hw.fans.node:main',
    'hardware_stack': 'jethr2_trials.hardware_stack:main',
    'trial_recorder': 'jethr2_trials.recorder:main',
    'takeoff_trial': 'jethr2_trials.takeoff_trial:main',
    'torque_bounds': 'jethr2_control.torque_bounds:main',
    'bag_recover': 'jethr2_trials.segmented_bag:main',
    'analyze_trial': 'jethr2_trials.analyze_trial:main',
    'review_trial': 'jethr2_trials.review_trial:main',
    'paper_experiment': 'jethr2_trials.paper_experiment:main',
    'trial_campaign': 'jethr2_trials.campaign:main',
    'estop': 'jethr2_ops.estop:main',
    'preflight': 'jethr2_ops.preflight:main',
    'operator': 'jethr2_ops.operator:main',
}

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(include=['jethr2_*']),
    data_files=[
        ('share/ament_index/resource_index/packages', [f'resource/{PACKAGE}']),
        (f'share/{PACKAGE}', ['package.xml']),
        (f'share/{PACKAGE}/urdf', glob('urdf/*.urdf')),
        (f'share/{PACKAGE}/config', glob('config/*.yaml')),
    ],
    # Dependencies come from package.xml (rosdep) or requirements.txt (plain venv).
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='Jet-HR2 software team',
    maintainer_email='jethr2-dev@example.com',
    description='Jet-HR2 thrust-vector attitude control, simulation and hardware bridges',
    license='Apache-2.0',
    entry_points={'console_scripts': [f'{name} = {target}' for name, target in EXECUTABLES.items()]},
)
