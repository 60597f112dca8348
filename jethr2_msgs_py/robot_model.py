"""Jet-HR2's kinematic tree read from the URDF: forward kinematics and centre of mass.

Pure numpy, no ROS and no physics engine, so the controller, the force model and the
tests share one reading of the robot (the URDF is the single source of masses and
geometry).
"""
import math
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from jethr2_msgs_py import contract

# config/postures.yaml's postures: P1-P3 are the paper's (Table 3), P0 our balanced one
PAPER_POSTURES = ('P1', 'P2', 'P3')
POSTURES = ('P0', *PAPER_POSTURES)
DEFAULT_POSTURE = 'P0'
PAPER_POSTURE = 'P1'  # what our reproduction of the paper's takeoffs stands in


@dataclass
class Joint:
    name: str
    kind: str
    parent: str
    child: str
    origin: np.ndarray  # 4x4 transform parent -> joint frame at zero angle
    axis: np.ndarray
    lower: float = 0.0
    upper: float = 0.0
    effort: float = 0.0
    velocity: float = 0.0


@dataclass
class Inertial:
    mass: float
    com: np.ndarray  # in the link frame


def _floats(text: str | None, default: str = '0 0 0') -> np.ndarray:
    return np.array([float(v) for v in (text or default).split()])


def _rpy_matrix(r: float, p: float, y: float) -> np.ndarray:
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return np.array([
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ])


def _child(element: ET.Element, tag: str) -> ET.Element:
    found = element.find(tag)
    if found is None:
        raise ValueError(f'URDF: <{element.tag} name="{element.get("name")}"> has no <{tag}>')
    return found


def _attribute(element: ET.Element, name: str) -> str:
    value = element.get(name)
    if value is None:
        raise ValueError(f'URDF: a <{element.tag}> without its {name!r}')
    return value


def _origin(element: ET.Element | None) -> np.ndarray:
    t = np.eye(4)
    if element is not None:
        t[:3, :3] = _rpy_matrix(*_floats(element.get('rpy')))
        t[:3, 3] = _floats(element.get('xyz'))
    return t


def _axis_rotation(axis: Sequence[float] | np.ndarray, angle: float) -> np.ndarray:
    """4x4 rotation by angle about a unit axis (Rodrigues)."""
    x, y, z = axis
    c, s, v = math.cos(angle), math.sin(angle), 1 - math.cos(angle)
    t = np.eye(4)
    t[:3, :3] = [
        [c + x * x * v, x * y * v - z * s, x * z * v + y * s],
        [y * x * v + z * s, c + y * y * v, y * z * v - x * s],
        [z * x * v - y * s, z * y * v + x * s, c + z * z * v],
    ]
    return t


class RobotModel:
    """The URDF's tree with base_link fixed at the origin."""

    def __init__(self, urdf_text: str):
        root = ET.fromstring(urdf_text)
        self.inertials: dict[str, Inertial] = {}
        for link in root.findall('link'):
            inertial = link.find('inertial')
            if inertial is not None:
                com = _origin(inertial.find('origin'))[:3, 3]
                self.inertials[_attribute(link, 'name')] = Inertial(
                    float(_attribute(_child(inertial, 'mass'), 'value')), com)
        self.joints: dict[str, Joint] = {}
        for j in root.findall('joint'):
            limit = j.find('limit')
            axis = j.find('axis')

            def bound(name: str, limit: ET.Element | None = limit) -> float:
                return float(limit.get(name, 0)) if limit is not None else 0.0
            self.joints[_attribute(j, 'name')] = Joint(
                name=_attribute(j, 'name'), kind=_attribute(j, 'type'),
                parent=_attribute(_child(j, 'parent'), 'link'),
                child=_attribute(_child(j, 'child'), 'link'),
                origin=_origin(j.find('origin')),
                axis=_floats(axis.get('xyz') if axis is not None else None, '1 0 0'),
                lower=bound('lower'), upper=bound('upper'), effort=bound('effort'),
                velocity=bound('velocity'),
            )
        self._joint_of_child = {j.child: j for j in self.joints.values()}
        self.total_mass = sum(i.mass for i in self.inertials.values())

    @classmethod
    def from_file(cls, path: str | Path) -> 'RobotModel':
        return cls(Path(path).read_text())

    def link_transform(self, link: str, joint_positions: Mapping[str, float]) -> np.ndarray:
        """4x4 pose of a link in base_link for joint angles {name: rad} (missing = 0)."""
        chain = []
        while link != contract.BASE_FRAME:
            joint = self._joint_of_child[link]
            chain.append(joint)
            link = joint.parent
        t = np.eye(4)
        for joint in reversed(chain):
            t = t @ joint.origin
            if joint.kind in ('revolute', 'continuous'):
                t = t @ _axis_rotation(joint.axis, joint_positions.get(joint.name, 0.0))
        return t

    def center_of_mass(self, joint_positions: Mapping[str, float]) -> np.ndarray:
        """CoM of the whole robot in base_link."""
        weighted = np.zeros(3)
        for link, inertial in self.inertials.items():
            t = self.link_transform(link, joint_positions)
            weighted += inertial.mass * (t[:3, :3] @ inertial.com + t[:3, 3])
        return weighted / self.total_mass

    def position(self, link: str, joint_positions: Mapping[str, float]) -> np.ndarray:
        return self.link_transform(link, joint_positions)[:3, 3]

    def limits(self, joint_name: str) -> tuple[float, float]:
        joint = self.joints[joint_name]
        return joint.lower, joint.upper


@dataclass
class Posture:
    """A takeoff posture: joint angles (rad) for all ten joints, legs alike."""

    name: str
    joint_positions: dict[str, float]
    foot_pitch_range: tuple[float, float]  # rad, the foot's pitch range in base_link (Table 3)


def load_postures(path: str | Path) -> tuple[dict[str, Posture], str]:
    data = yaml.safe_load(Path(path).read_text())
    postures = {}
    for name, spec in data['postures'].items():
        angles = {j: math.radians(spec['joints_deg'][j]) for j in contract.LEG_JOINTS}
        # the paper's postures take it from Table 3; ours gives its own
        foot_range_deg = (spec['foot_pitch_range_deg'] if 'foot_pitch_range_deg' in spec
                          else spec['table3']['foot_pitch_range_deg'])
        postures[name] = Posture(
            name=name,
            joint_positions={f'{leg}_{j}': a for leg in contract.LEGS for j, a in angles.items()},
            foot_pitch_range=(math.radians(foot_range_deg[0]), math.radians(foot_range_deg[1])),
        )
    return postures, data['default_posture']


def foot_pitch(joint_positions: Mapping[str, float], leg: str) -> float:
    """Pitch of a foot in base_link (rad): with hip roll and yaw at 0 the three pitch
    joints share the +y axis, so their angles add."""
    return sum(joint_positions[f'{leg}_{j}'] for j in ('hip_pitch', 'knee', 'ankle_pitch'))
