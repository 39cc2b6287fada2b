"""The robot as a kinematic tree of links and joints, built from a RobotParams (no ROS).

The closed chains of the Isoglide T3 cannot be one URDF tree, so the tree cuts them: each
arm is a branch base -> slider_j (active prismatic joint along e_j) -> link2_j (phi1_j)
-> link3_j (phi2_j) -> end_j (phi3_j, at the platform joint D_j); the platform hangs on
the carrier arm's end link by a fixed joint, and the other arms' end links are where the
loops would close (:attr:`Description.closures`). With phi3_j = -(phi1_j + phi2_j), every
end link has the orientation of its slider, as the platform joint has on a platform that
only translates.

Frames (MODEL.md's conventions): an arm's slider and end frames have x = u_j, y = w_j,
z = e_j; link 2 and link 3 turn about their z (= e_j), x along the link, so that phi1_j is
link 2's angle from u_j and phi2_j link 3's from link 2, exactly the model's angles. The
base and the platform frames are the base frame's axes; the platform frame sits at the
platform point E.

Inertials are the parameter file's: masses, centres of mass along the links, and the
moment about the joint axis through the centre of mass (MODEL.md erratum 5: the transverse
moment). The moments the file does not hold (they enter no force: the slider and the
platform only translate, a link turns only about e_j) are the paper's Table 1 values for
the same shapes, scaled by the file's mass: see :func:`link_inertia`.
"""

import math
from collections.abc import Iterator
from dataclasses import dataclass, field

import numpy as np

from isoglide_ros.constants import AXES
from isoglide_ros.errors import ParameterError
from isoglide_ros.model.arm import ARM_AXES
from isoglide_ros.model.params import ArmParams, LinkParams, RobotParams
from isoglide_ros.model.types import ArrayLike, FloatArray

BASE = 'base_link'
PLATFORM = 'platform'
CARRIER = 'a'           # the arm whose chain carries the platform
ROBOT_NAME = 'isoglide_t3'
PASSIVE = ('phi1', 'phi2', 'phi3')
# Table 1 of the paper: the moments the parameter file has no field for, at its masses
TABLE1_SLIDER = (0.98, 9.14e-4, 1.96e-4)        # kg; transverse, along e_j [kg m^2]
TABLE1_LINK_AXIAL = (6.17, 1.235e-3)            # kg; about the link's long axis [kg m^2]
TABLE1_PLATFORM = (5.66, 5.302e-2)              # kg; each principal moment [kg m^2]
# simple visuals [m]
LINK_RADIUS = 0.02
SLIDER_SIZE = (0.08, 0.08, 0.1)                 # along u, w, e
PIN_RADIUS = 0.03
PLATFORM_RADIUS = 0.05
RAIL_RADIUS = 0.012
COLOURS = {'arm_a': (0.85, 0.25, 0.2, 1.0), 'arm_b': (0.25, 0.7, 0.3, 1.0),
           'arm_c': (0.2, 0.4, 0.85, 1.0), PLATFORM: (0.95, 0.65, 0.15, 1.0),
           'rail': (0.6, 0.6, 0.6, 1.0)}


@dataclass(frozen=True, eq=False)
class Origin:
    """A rigid transform: translation `xyz` [m] and rotation matrix `rotation` (3, 3)."""

    xyz: FloatArray = field(default_factory=lambda: np.zeros(3))
    rotation: FloatArray = field(default_factory=lambda: np.eye(3))

    @property
    def matrix(self) -> FloatArray:
        """The homogeneous 4 x 4 matrix."""
        out = np.eye(4)
        out[:3, :3] = self.rotation
        out[:3, 3] = self.xyz
        return out

    @property
    def rpy(self) -> tuple[float, float, float]:
        """URDF's roll, pitch, yaw [rad]: rotation = Rz(yaw) Ry(pitch) Rx(roll)."""
        return rpy_of(self.rotation)

    @property
    def quaternion(self) -> tuple[float, float, float, float]:
        """(w, x, y, z), w >= 0."""
        return quaternion_of(self.rotation)


@dataclass(frozen=True)
class Inertial:
    """Mass [kg], centre of mass `com` in the link frame [m], principal moments about the
    link frame's axes through the centre of mass `moments` (ixx, iyy, izz) [kg m^2]."""

    mass: float
    com: tuple[float, float, float]
    moments: tuple[float, float, float]


@dataclass(frozen=True, eq=False)
class Shape:
    """A visual: 'box' (size = full edges), 'cylinder' (radius, length, along its z) or
    'sphere' (radius), placed by `origin` in its link's frame, coloured by `material`."""

    kind: str
    size: tuple[float, ...]
    origin: Origin
    material: str


@dataclass(frozen=True, eq=False)
class Link:
    """A body of the tree; `inertial` None for a massless frame."""

    name: str
    inertial: Inertial | None = None
    visuals: tuple[Shape, ...] = ()


@dataclass(frozen=True, eq=False)
class Joint:
    """A joint of the tree: `kind` 'prismatic', 'continuous' or 'fixed'; the child frame is
    origin * motion(value) in the parent's, the motion along or about `axis` (always z).

    `arm` and `role` say what it is in the robot: role 'active' (the slider), 'phi1',
    'phi2', 'phi3' (passive) or 'mount' (the platform on the carrier's end link).
    """

    name: str
    kind: str
    parent: str
    child: str
    origin: Origin
    arm: str
    role: str
    lower: float = 0.0      # prismatic: the workspace's bounds [m]
    upper: float = 0.0
    effort: float = 0.0     # prismatic: the drive's force_limit [N]
    velocity: float = 0.0   # prismatic: the drive's velocity_limit [m/s]
    axis: tuple[float, float, float] = (0.0, 0.0, 1.0)

    def transform(self, value: float) -> FloatArray:
        """The child frame in the parent's at joint value `value` [m or rad], 4 x 4."""
        motion = np.eye(4)
        if self.kind == 'prismatic':
            motion[2, 3] = value
        elif self.kind == 'continuous':
            c, s = math.cos(value), math.sin(value)
            motion[:2, :2] = ((c, -s), (s, c))
        return self.origin.matrix @ motion


@dataclass(frozen=True, eq=False)
class Closure:
    """Where a loop would close: `end` (an arm's end link) coincides with the frame
    `offset` of `platform` (the platform joint D_j, oriented as the arm's slider)."""

    arm: str
    end: str
    platform: str
    offset: Origin


@dataclass(frozen=True, eq=False)
class Description:
    """The tree: links, joints (each after the joint that places its parent link), the loop
    closures, the colours, and the parameters it was made from."""

    name: str
    links: tuple[Link, ...]
    joints: tuple[Joint, ...]
    closures: tuple[Closure, ...]
    materials: dict[str, tuple[float, float, float, float]]
    params: RobotParams

    def link(self, name: str) -> Link:
        """The link called `name` (KeyError if none)."""
        return {link.name: link for link in self.links}[name]

    def joint(self, name: str) -> Joint:
        """The joint called `name` (KeyError if none)."""
        return {joint.name: joint for joint in self.joints}[name]

    @property
    def active_joints(self) -> tuple[Joint, ...]:
        """The sliders' joints, in the order a, b, c."""
        return tuple(j for j in self.joints if j.role == 'active')

    @property
    def movable_joints(self) -> tuple[Joint, ...]:
        """Every joint but the fixed ones: what full_joint_states names, in this order."""
        return tuple(j for j in self.joints if j.kind != 'fixed')

    @property
    def fixed_joints(self) -> tuple[Joint, ...]:
        return tuple(j for j in self.joints if j.kind == 'fixed')

    def bodies(self) -> Iterator[Link]:
        """The links with a mass."""
        return (link for link in self.links if link.inertial is not None)


def axes_of(arm: int) -> FloatArray:
    """Rotation whose columns are u_j, w_j, e_j of arm `arm` (0, 1, 2): the arm's frame."""
    e, u, w = ARM_AXES[arm]
    eye = np.eye(3)
    return np.stack([eye[u], eye[w], eye[e]], axis=1)


def rpy_of(rotation: ArrayLike) -> tuple[float, float, float]:
    """URDF roll, pitch, yaw of a rotation matrix (fixed axes x, y, z)."""
    r = np.asarray(rotation, dtype=float)
    pitch = math.asin(max(-1.0, min(1.0, -r[2, 0])))
    if abs(r[2, 0]) < 1.0 - 1e-12:
        roll = math.atan2(r[2, 1], r[2, 2])
        yaw = math.atan2(r[1, 0], r[0, 0])
    else:                      # gimbal lock: roll and yaw turn about one axis, yaw taken 0
        roll = math.atan2(-r[1, 2], r[1, 1])
        yaw = 0.0
    return (roll, pitch, yaw)


def quaternion_of(rotation: ArrayLike) -> tuple[float, float, float, float]:
    """(w, x, y, z) of a rotation matrix, w >= 0 (Shepperd's method)."""
    r = np.asarray(rotation, dtype=float)
    trace = r[0, 0] + r[1, 1] + r[2, 2]
    if trace > 0.0:
        s = 2.0 * math.sqrt(1.0 + trace)
        q = (0.25 * s, (r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s,
             (r[1, 0] - r[0, 1]) / s)
    else:
        i = int(np.argmax(np.diag(r)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * math.sqrt(1.0 + r[i, i] - r[j, j] - r[k, k])
        v = [0.0, 0.0, 0.0]
        v[i] = 0.25 * s
        v[j] = (r[j, i] + r[i, j]) / s
        v[k] = (r[k, i] + r[i, k]) / s
        q = ((r[k, j] - r[j, k]) / s, v[0], v[1], v[2])
    sign = -1.0 if q[0] < 0 else 1.0
    return (sign * q[0], sign * q[1], sign * q[2], sign * q[3])


def link_inertia(link: LinkParams) -> tuple[float, float, float]:
    """Principal moments (along the link, transverse in the arm plane, about e_j) [kg m^2].

    About e_j and transverse: the file's `inertia` (the transverse moment of a slender link,
    MODEL.md erratum 5). Along the link: Table 1's 1.235e-3 kg m^2 scaled by the mass, at
    most 2 `inertia` so that the three moments stay a physical body's (each at most the sum
    of the other two); it enters no force, as the link turns only about e_j.
    """
    axial = min(TABLE1_LINK_AXIAL[1] * link.mass / TABLE1_LINK_AXIAL[0], 2.0 * link.inertia)
    return (axial, link.inertia, link.inertia)


def slider_inertia(arm: ArmParams) -> tuple[float, float, float]:
    """Table 1's slider moments scaled by the file's slider mass (x = u, y = w, z = e)."""
    scale = arm.slider_mass / TABLE1_SLIDER[0]
    return (TABLE1_SLIDER[1] * scale, TABLE1_SLIDER[1] * scale, TABLE1_SLIDER[2] * scale)


def platform_inertia(params: RobotParams) -> tuple[float, float, float]:
    """Table 1's platform moment scaled by the file's platform mass, about every axis."""
    moment = TABLE1_PLATFORM[1] * params.platform.mass / TABLE1_PLATFORM[0]
    return (moment, moment, moment)


def reach_radius(params: RobotParams, arm: ArmParams) -> float:
    """Largest |rho| = |D_j - B_j| in the arm plane the singularity margin accepts [m]."""
    l2, l3 = arm.link2.length, arm.link3.length
    cos_max = math.sqrt(1.0 - params.singularity_margin ** 2)
    return math.sqrt(l2 * l2 + l3 * l3 + 2.0 * l2 * l3 * cos_max)


def joint_ranges(params: RobotParams) -> list[tuple[float, float]]:
    """(lower, upper) of each active joint [m]: outside it no arm reaches its platform joint.

    Joint k is an in-plane coordinate of the two arms j whose plane holds axis k (rho_u or
    rho_w = q_k + a constant), and |rho| <= reach_radius: the bounds are the intersection of
    those two intervals. Necessary, not sufficient: inside, the planners' workspace check
    decides (three arms at once).
    """
    ranges = []
    for k in range(3):
        lower, upper = -math.inf, math.inf
        for c, arm in zip(params.arm_constants, params.arms):
            for index, offset in ((c.u, c.rho_offset_u), (c.w, c.rho_offset_w)):
                if index == k:
                    radius = reach_radius(params, arm)
                    lower = max(lower, -radius - offset)
                    upper = min(upper, radius - offset)
        ranges.append((lower, upper))
    return ranges


def passive_joint_names(params: RobotParams) -> tuple[str, ...]:
    """phi1_j, phi2_j, phi3_j of arms a, b, c, in that order."""
    del params  # the names do not depend on the robot; the argument keeps one signature
    return tuple(f'{role}_{arm}' for arm in AXES for role in PASSIVE)


def describe(params: RobotParams, name: str = ROBOT_NAME) -> Description:
    """The tree of the robot `params` (see the module's docstring).

    Raises:
        ParameterError: an active joint name that is also a link or passive joint name.
    """
    clash = set(params.joint_names) & (set(passive_joint_names(params)) | {'platform_mount'})
    if clash:
        raise ParameterError(f'joint_names: {sorted(clash)} is a passive joint of the '
                             'description; choose other names')
    links = [Link(BASE, None, tuple(_rails(params)))]
    joints: list[Joint] = []
    closures = []
    l4 = np.asarray(params.platform.offsets, dtype=float)
    for k, (arm_name, arm, joint_name, (lower, upper)) in enumerate(zip(
            AXES, params.arms, params.joint_names, joint_ranges(params))):
        frame = axes_of(k)
        u, w, e = frame[:, 0], frame[:, 1], frame[:, 2]
        slider, link2, link3, end = (f'slider_{arm_name}', f'link2_{arm_name}',
                                     f'link3_{arm_name}', f'end_{arm_name}')
        colour = f'arm_{arm_name}'
        l2, l3 = arm.link2.length, arm.link3.length
        links += [
            Link(slider, Inertial(arm.slider_mass, (0.0, 0.0, 0.0), slider_inertia(arm)),
                 (Shape('box', SLIDER_SIZE, Origin(), colour),)),
            Link(link2, Inertial(arm.link2.mass, (arm.link2.com, 0.0, 0.0),
                                 link_inertia(arm.link2)), _bar(l2, colour)),
            Link(link3, Inertial(arm.link3.mass, (arm.link3.com, 0.0, 0.0),
                                 link_inertia(arm.link3)), _bar(l3, colour)),
            Link(end, None, (Shape('cylinder', (PIN_RADIUS, 2.5 * PIN_RADIUS), Origin(),
                                   colour),))]
        rail = arm.rail_offset[0] * u + arm.rail_offset[1] * w
        joints += [
            Joint(joint_name, 'prismatic', BASE, slider, Origin(rail, frame), arm_name,
                  'active', lower, upper, arm.drive.force_limit, arm.drive.velocity_limit),
            Joint(f'phi1_{arm_name}', 'continuous', slider, link2, Origin(), arm_name, 'phi1'),
            Joint(f'phi2_{arm_name}', 'continuous', link2, link3,
                  Origin(np.array([l2, 0.0, 0.0])), arm_name, 'phi2'),
            Joint(f'phi3_{arm_name}', 'continuous', link3, end,
                  Origin(np.array([l3, 0.0, 0.0])), arm_name, 'phi3')]
        # D_j - E in the base frame: the slider's plane along e_j, the joint offset in-plane
        d_offset = l4[k] * e + arm.joint_offset[0] * u + arm.joint_offset[1] * w
        if arm_name == CARRIER:
            joints.append(Joint('platform_mount', 'fixed', end, PLATFORM,
                                Origin(frame.T @ -d_offset, frame.T), arm_name, 'mount'))
        else:
            closures.append(Closure(arm_name, end, PLATFORM, Origin(d_offset, frame)))
    links.append(Link(PLATFORM, Inertial(params.platform.mass, (0.0, 0.0, 0.0),
                                         platform_inertia(params)),
                      tuple(_platform_visuals(params))))
    materials = dict(COLOURS)
    return Description(name, tuple(links), tuple(joints), tuple(closures), materials, params)


def _bar(length: float, material: str) -> tuple[Shape, ...]:
    """A link drawn as a cylinder from its joint to the next along its x."""
    along_x = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])  # Ry(pi/2)
    return (Shape('cylinder', (LINK_RADIUS, length),
                  Origin(np.array([length / 2.0, 0.0, 0.0]), along_x), material),
            Shape('cylinder', (PIN_RADIUS, 2.5 * PIN_RADIUS), Origin(), material))


def _rails(params: RobotParams) -> Iterator[Shape]:
    """Each slider's rail along e_j, over its joint's range."""
    for k, (arm, (lower, upper)) in enumerate(zip(params.arms, joint_ranges(params))):
        frame = axes_of(k)
        rail = arm.rail_offset[0] * frame[:, 0] + arm.rail_offset[1] * frame[:, 1]
        centre = rail + 0.5 * (lower + upper) * frame[:, 2]
        yield Shape('cylinder', (RAIL_RADIUS, upper - lower), Origin(centre, frame), 'rail')


def _platform_visuals(params: RobotParams) -> Iterator[Shape]:
    """A sphere at E and a bar from E to each platform joint D_j."""
    yield Shape('sphere', (PLATFORM_RADIUS,), Origin(), PLATFORM)
    l4 = params.platform.offsets
    for k, arm in enumerate(params.arms):
        frame = axes_of(k)
        d = l4[k] * frame[:, 2] + arm.joint_offset[0] * frame[:, 0] \
            + arm.joint_offset[1] * frame[:, 1]
        length = float(np.linalg.norm(d))
        if length < 1e-9:
            continue
        z = d / length
        x = np.cross(z, [1.0, 0.0, 0.0] if abs(z[0]) < 0.9 else [0.0, 1.0, 0.0])
        x /= np.linalg.norm(x)
        rotation = np.stack([x, np.cross(z, x), z], axis=1)
        yield Shape('cylinder', (LINK_RADIUS, length), Origin(d / 2.0, rotation), PLATFORM)


__all__ = ['BASE', 'CARRIER', 'PLATFORM', 'PASSIVE', 'ROBOT_NAME', 'Closure', 'Description',
           'Inertial', 'Joint', 'Link', 'Origin', 'Shape', 'axes_of', 'describe',
           'joint_ranges', 'link_inertia', 'passive_joint_names', 'platform_inertia',
           'quaternion_of', 'reach_radius', 'rpy_of', 'slider_inertia']
