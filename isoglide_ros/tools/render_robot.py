"""The picture of doc/description.md and the README: the description rendered by MuJoCo's
offscreen renderer (EGL here: MUJOCO_GL=egl), the robot posed by full joint states, with
the feedforward forces as the robot_state node's arrows (scaled against the drive limits).

    MUJOCO_GL=egl python -m isoglide_ros.tools.render_robot [--output doc/robot.png]

Needs the `mujoco` wheel (requirements.txt, for the tests); no ROS.
"""

import argparse
import os
import sys
from collections.abc import Sequence

import numpy as np

from isoglide_ros.description import describe, force_arrows, full_joint_names, full_positions
from isoglide_ros.description.mjcf import mjcf_text
from isoglide_ros.model.dynamics import inverse_dynamics
from isoglide_ros.model.paper import DURATION, P1, P2, paper_move
from isoglide_ros.model.params import RobotParams

ARROW_LENGTH = 1.0   # m at a drive's force_limit (the node's default is shorter: 0.4 m)


def render(params: RobotParams, q: Sequence[float], qd: Sequence[float],
           qdd: Sequence[float], width: int = 960, height: int = 720) -> np.ndarray:
    """An RGB image (height, width, 3) of the robot at q with its force arrows."""
    os.environ.setdefault('MUJOCO_GL', 'egl')
    import mujoco
    model = mujoco.MjModel.from_xml_string(mjcf_text(describe(params)))
    data = mujoco.MjData(model)
    positions = dict(zip(full_joint_names(params), full_positions(params, q)))
    for i in range(model.njnt):
        data.qpos[model.jnt_qposadr[i]] = positions[model.joint(i).name]
    mujoco.mj_forward(model, data)
    camera = mujoco.MjvCamera()
    camera.lookat[:] = (0.35, 0.45, 0.45)
    camera.distance, camera.azimuth, camera.elevation = 3.1, -135.0, -22.0
    renderer = mujoco.Renderer(model, height, width)
    renderer.update_scene(data, camera)
    scene = renderer.scene
    forces = inverse_dynamics(params, q, qd, qdd)
    for arrow in force_arrows(params, q, forces, ARROW_LENGTH):
        if scene.ngeom + 2 > scene.maxgeom or np.allclose(arrow.start, arrow.end):
            continue
        direction = (arrow.end - arrow.start) / np.linalg.norm(arrow.end - arrow.start)
        head = min(0.06, float(np.linalg.norm(arrow.end - arrow.start)))  # m
        neck = arrow.end - head * direction
        # a shaft and a head, two capsules (MuJoCo's arrow geoms drew short here)
        for radius, start, end in ((0.012, arrow.start, neck), (0.03, neck, arrow.end)):
            kind = mujoco.mjtGeom.mjGEOM_CAPSULE
            geom = scene.geoms[scene.ngeom]
            mujoco.mjv_initGeom(geom, kind, np.zeros(3), np.zeros(3), np.zeros(9),
                                np.array(arrow.rgba, dtype=np.float32))
            mujoco.mjv_connector(geom, kind, radius, start, end)
            scene.ngeom += 1
    return renderer.render()


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog='render_robot', description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--output', default='doc/robot.png')
    parser.add_argument('--time', type=float, default=0.5 * DURATION,
                        help='time on the paper\'s move [s] (default: its middle)')
    args = parser.parse_args(sys.argv[1:] if argv is None else argv)
    params = RobotParams()
    q, qd, qdd = (x[0] for x in paper_move(np.array([args.time])))
    image = render(params, q, qd, qdd)
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    figure = plt.figure(figsize=(image.shape[1] / 100, image.shape[0] / 100), dpi=100)
    axes = figure.add_axes((0, 0, 1, 1))
    axes.imshow(image)
    axes.axis('off')
    forces = inverse_dynamics(params, q, qd, qdd)
    axes.text(12, 28, f'Isoglide T3 at q = {np.round(q, 3).tolist()} m on the paper\'s move '
              f'(P1 {list(P1)} to P2 {list(P2)})', color='white', fontsize=11)
    axes.text(12, 52, 'arrows: drive forces F_Aa, F_Ab, F_Ac = '
              f'{", ".join(f"{f:.1f}" for f in forces)} N (1 m at the 600 N rating); '
              'arm a red, b green, c blue', color='white', fontsize=9)
    figure.savefig(args.output, dpi=100)
    print(f'render_robot: {args.output}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
