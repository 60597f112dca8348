"""The as-built uncertainty of Jet-HR2: how far a real robot may be from its model, each
error with a distribution and the reason for it. No ROS here.

draw(seed, index, spread) gives trial `index` of a campaign its own error set, from its
own random stream: the same whatever the number of workers or the order they run in.
`spread` widens (> 1) or narrows (< 1) every distribution about its centre at once.

Normal distributions are cut at 3 sigma (a build beyond that is a different robot, not a
tolerance); every value is then kept inside its physical bounds. Centres are the nominal
build's values where the nominal build sets one (jethr2_sim.physics PLANT_PARAMETERS).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from jethr2_msgs_py import contract

NORMAL_CUT_SIGMA = 3.0


@dataclass(frozen=True)
class Tolerance:
    name: str  # the campaign.csv column
    kind: str  # 'normal' (width = sigma) or 'uniform' (width = half-width)
    centre: float
    width: float  # at spread 1
    reason: str
    low: float = -math.inf  # physical bounds
    high: float = math.inf

    def draw(self, rng: np.random.Generator, spread: float) -> float:
        width = self.width * spread
        if self.kind == 'normal':
            value = self.centre + width * _cut_normal(rng)
        else:
            value = self.centre + width * rng.uniform(-1.0, 1.0)
        return float(min(self.high, max(self.low, value)))


def _cut_normal(rng: np.random.Generator) -> float:
    """A standard normal draw cut at NORMAL_CUT_SIGMA (redrawn beyond it)."""
    while True:
        value = rng.standard_normal()
        if abs(value) <= NORMAL_CUT_SIGMA:
            return float(value)


FAN_COLUMNS = tuple(f'fan_thrust_error_{name}' for name in contract.FAN_NAMES)

TOLERANCES = (
    Tolerance('com_offset_x_m', 'normal', 0.005, 0.012,
              'CoM ahead of the URDF: Table 3 comes from CAD, and the battery, the cables and the '
              'fan mounts are placed by hand. The paper\'s flights imply +36 mm (the paper build, '
              'README), which lies at 2.6 sigma, inside the 3-sigma cut.'),
    Tolerance('com_offset_y_m', 'normal', 0.0, 0.004,
              'CoM to the side: the robot is built left-right symmetric, so only the cable '
              'runs and the battery\'s seat move it (a few mm).'),
    Tolerance('com_offset_z_m', 'normal', 0.0, 0.010,
              'CoM height: it needs a pendulum test to measure, and nobody did one. 1 cm.'),
    Tolerance('mass_error', 'normal', 0.0, 0.03,
              'Total mass against the URDF\'s 17.0 kg, every link in proportion: cables, '
              'fasteners and glue. The paper gives 17 kg to two digits, so about 3 %.',
              -0.2, 0.2),
    Tolerance('ankle_position_error_deg', 'normal', 0.0, 2.0,
              'Left minus right ankle angle at equal command: each ODrive\'s position error '
              'under the foot fan\'s load, plus the zero found at calibration. The nominal '
              'build has 2 deg and the paper build 3 deg (the paper\'s fast spin without yaw '
              'control).', -20.0, 20.0),
    *(Tolerance(column, 'normal', 0.0, 0.03,
                f'Thrust of the {name} against its curve: fan-to-fan spread of 90 mm EDFs and '
                'their ESCs\' calibration, a few %. The pack\'s voltage sag is not drawn here: '
                'the plant has no battery yet, and fan_bridge\'s compensation is off by '
                'default. The paper build has +3 % on every fan.', -0.3, 0.3)
      for column, name in zip(FAN_COLUMNS, contract.FAN_NAMES)),
    Tolerance('fan_time_constant_s', 'uniform', 0.095, 0.055,
              'Spool-up time constant: "plausible 40-150 ms for 90 mm EDFs" (docs/hardware, fans '
              'and ESCs). Not yet measured on this robot.', 0.005, 1.0),
    Tolerance('fan_reaction_torque_m', 'uniform', 0.02, 0.01,
              'Rotor reaction torque per newton of thrust: it depends on the rotor and the duct. '
              'Nominal 0.02 m, +-50 % until a torque stand measures it.', 0.0, 0.2),
    Tolerance('gyro_bias_rad_s', 'uniform', 0.001, 0.0005,
              'Sigma of the gyro bias that the plant draws for each trial from its seed: '
              'in-run bias of a MEMS INS of the INS550 class after its start-up calibration.',
              0.0, 0.1),
    Tolerance('accel_bias_m_s2', 'uniform', 0.02, 0.01,
              'Sigma of the accelerometer bias drawn per trial: 1-3 mg for this class of INS.',
              0.0, 1.0),
    Tolerance('imu_latency_s', 'uniform', 0.004, 0.003,
              'INS550 measurement-to-publication delay: its filter, the 230400-baud frame '
              '(2.4 ms) and the USB-serial adapter. 1-7 ms.', 0.0, 0.1),
    Tolerance('ankle_backlash_deg', 'uniform', 1.0, 1.0,
              'Play of each ankle\'s 28:50 belt drive, 0-2 deg as tensioned. The paper build '
              'has 1.5 deg. It stands for the joints\' position-loop stiffness too: the plant\'s '
              'joints follow as fast as their effort and velocity limits let them, so a stiffer '
              'or softer loop changes little there, while play does.', 0.0, 10.0),
    Tolerance('joint_latency_s', 'uniform', 0.005, 0.005,
              'Joint command to joint action: the 1 Mbit/s CAN bus with 10 axes, and the ODrive\'s '
              'loop. 0-10 ms.', 0.0, 0.2),
    Tolerance('foot_friction', 'uniform', 0.8, 0.3,
              'Sole on floor: rubber on concrete, tiles or a mat, 0.5-1.1.', 0.05, 3.0),
    Tolerance('foot_fan_tilt_deg', 'normal', 0.0, 1.0,
              'The foot fan\'s thrust axis against its sole: a printed duct mount, 1 deg.',
              -30.0, 30.0),
)
NAMES = tuple(t.name for t in TOLERANCES)


def draw(seed: int, index: int, spread: float = 1.0) -> dict[str, float]:
    """The error set of trial `index` of campaign `seed`, in TOLERANCES order."""
    if spread < 0.0:
        raise ValueError(f'spread must be >= 0, not {spread}')
    rng = np.random.default_rng([seed, index])
    return {t.name: t.draw(rng, spread) for t in TOLERANCES}


def trial_seed(seed: int, index: int) -> int:
    """The plant's seed (IMU noise, the biases' draw) of trial `index`: its own stream too."""
    return int(np.random.SeedSequence([seed, index, 1]).generate_state(1)[0] & 0x7FFFFFFF)


def plant_parameters(errors: dict[str, float]) -> dict[str, Any]:
    """sim_plant parameters of an error set (PLANT_PARAMETERS names)."""
    parameters: dict[str, Any] = {name: value for name, value in errors.items()
                  if not name.startswith(('com_offset_', 'fan_thrust_error_'))}
    parameters['com_offset_m'] = [errors[f'com_offset_{axis}_m'] for axis in 'xyz']
    parameters['fan_thrust_error'] = [errors[column] for column in FAN_COLUMNS]
    return parameters
