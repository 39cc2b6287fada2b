"""The description as MJCF for MuJoCo, the loops closed by equality constraints (no ROS).

The bodies, joints and inertials are the tree's (tree.describe), with three differences a
simulator needs:

- the carrier arm's end link holds the platform as a child body (the fixed joint of the
  URDF); the other arms end at link 3, without end links or phi3 joints, since a massless
  body on a joint is no body to MuJoCo;
- each of those arms is closed on the platform by two ``connect`` constraints, at the
  platform joint D_j and ``AXIS_SPAN`` further along e_j: two points of the hinge's axis
  held together are that revolute joint (sites on both bodies, so the constraint does not
  depend on the model's reference pose);
- each slider has a ``motor`` actuator (force = control, clamped to the drive's
  force_limit as the drives clamp it) and the slider friction as joint damping (the viscous
  term) and frictionloss (the Coulomb term: MuJoCo's is a true dry friction, where the
  model's is tanh-smoothed over velocity_band).

The closure is soft, as every MuJoCo constraint: `solref` (time constant, damping ratio)
sets how fast a violation decays; it must stay above two time steps. Contacts are off.
"""

import xml.etree.ElementTree as ET
from collections.abc import Sequence

import numpy as np

from isoglide_ros.constants import AXES
from isoglide_ros.description.tree import CARRIER, PLATFORM, Description, Link, Origin, Shape
from isoglide_ros.description.urdf import number, numbers

TIMESTEP = 0.0005               # s
SOLREF = (0.002, 1.0)           # s, -: the closure's time constant and damping ratio
SOLIMP = (0.99, 0.999, 0.001)   # impedance of the closure (dmin, dmax, width [m])
AXIS_SPAN = 0.1                 # m between the two connect points of a closing joint


def _pose(element: ET.Element, origin: Origin) -> None:
    element.set('pos', numbers(origin.xyz))
    element.set('quat', numbers(origin.quaternion))


def _geom(parent: ET.Element, shape: Shape) -> None:
    geom = ET.SubElement(parent, 'geom', material=shape.material)
    _pose(geom, shape.origin)
    if shape.kind == 'box':
        geom.set('type', 'box')
        geom.set('size', numbers(np.asarray(shape.size) / 2.0))     # half edges
    elif shape.kind == 'cylinder':
        geom.set('type', 'cylinder')
        geom.set('size', numbers((shape.size[0], shape.size[1] / 2.0)))   # half length
    else:
        geom.set('type', 'sphere')
        geom.set('size', number(shape.size[0]))


def _body(parent: ET.Element, link: Link, origin: Origin) -> ET.Element:
    body = ET.SubElement(parent, 'body', name=link.name)
    _pose(body, origin)
    if link.inertial is not None:
        ET.SubElement(body, 'inertial', pos=numbers(link.inertial.com),
                      mass=number(link.inertial.mass),
                      diaginertia=numbers(link.inertial.moments))
    for shape in link.visuals:
        _geom(body, shape)
    return body


def mjcf_text(description: Description, timestep: float = TIMESTEP,
              solref: Sequence[float] = SOLREF, solimp: Sequence[float] = SOLIMP,
              source: str = 'the default robot') -> str:
    """The MJCF document of `description` (see the module's docstring)."""
    params = description.params
    model = ET.Element('mujoco', model=description.name)
    ET.SubElement(model, 'compiler', angle='radian', autolimits='true')
    option = ET.SubElement(model, 'option', timestep=number(timestep),
                           gravity=numbers(params.gravity), integrator='implicitfast')
    ET.SubElement(option, 'flag', contact='disable')
    default = ET.SubElement(model, 'default')
    ET.SubElement(default, 'geom', contype='0', conaffinity='0', density='0')   # visual only
    ET.SubElement(default, 'site', group='4')      # the closure's points: hidden by default
    ET.SubElement(default, 'equality', solref=numbers(solref), solimp=numbers(solimp))
    visual = ET.SubElement(model, 'visual')
    ET.SubElement(visual, 'headlight', ambient='0.4 0.4 0.4', diffuse='0.5 0.5 0.5')
    ET.SubElement(visual, 'global', offwidth='1600', offheight='1200')
    asset = ET.SubElement(model, 'asset')
    ET.SubElement(asset, 'texture', type='skybox', builtin='gradient', rgb1='0.55 0.6 0.68',
                  rgb2='0.12 0.13 0.16', width='256', height='256')
    for name, rgba in description.materials.items():
        ET.SubElement(asset, 'material', name=name, rgba=numbers(rgba))
    world = ET.SubElement(model, 'worldbody')
    ET.SubElement(world, 'light', pos='1.5 -1.5 3', dir='-0.4 0.4 -1', directional='true')
    for shape in description.link('base_link').visuals:
        _geom(world, shape)
    bodies = {'base_link': world}
    closing = {c.arm: c for c in description.closures}
    equality = ET.Element('equality')
    actuators = ET.Element('actuator')
    platform_sites = []
    for joint in description.joints:
        if joint.role == 'phi3' and joint.arm != CARRIER:
            parent = bodies[joint.parent]       # link 3: its end sites, on the axis of D_j
            closure = closing[joint.arm]
            e = closure.offset.rotation[:, 2]
            for suffix, along in (('', 0.0), ('_axis', AXIS_SPAN)):
                end = joint.origin.xyz + np.array([0.0, 0.0, along])
                ET.SubElement(parent, 'site', name=f'end_{joint.arm}{suffix}', pos=numbers(end),
                              size='0.01')
                platform_sites.append(ET.Element(
                    'site', name=f'platform_{joint.arm}{suffix}',
                    pos=numbers(closure.offset.xyz + along * e), size='0.01'))
                ET.SubElement(equality, 'connect', name=f'close_{joint.arm}{suffix}',
                              site1=f'end_{joint.arm}{suffix}',
                              site2=f'platform_{joint.arm}{suffix}')
            continue
        body = _body(bodies[joint.parent], description.link(joint.child), joint.origin)
        bodies[joint.child] = body
        if joint.kind == 'prismatic':
            arm = params.arms[AXES.index(joint.arm)]
            ET.SubElement(body, 'joint', name=joint.name, type='slide', axis=numbers(joint.axis),
                          range=numbers((joint.lower, joint.upper)),
                          damping=number(arm.friction.viscous),
                          frictionloss=number(arm.friction.coulomb))
            ET.SubElement(actuators, 'motor', name=joint.name, joint=joint.name, gear='1',
                          ctrlrange=numbers((-joint.effort, joint.effort)))
        elif joint.kind == 'continuous':
            ET.SubElement(body, 'joint', name=joint.name, type='hinge', axis=numbers(joint.axis))
    bodies[PLATFORM].extend(platform_sites)
    model.append(equality)
    model.append(actuators)
    ET.indent(model)
    header = (f'<!-- {description.name}: generated by isoglide_ros (describe) from {source}. '
              'Edit the parameter file, not this file. -->\n')
    return header + ET.tostring(model, encoding='unicode') + '\n'


__all__ = ['AXIS_SPAN', 'SOLIMP', 'SOLREF', 'TIMESTEP', 'mjcf_text']
