"""The 100 m track: floor, start/finish and lane lines, sky, light and a tracking camera.

The track runs along world +x: start line at x = 0, finish line at x = 100 m. Only the floor
plane collides (MuJoCo planes are infinite for collision; its size only matters for drawing);
every marking is a visual-only thin box (contype = conaffinity = 0) a hair above the floor.
"""

from __future__ import annotations

from cassie_dash.model.constants import FLOOR_GEOM
from cassie_dash.model.geometry import FLOOR_BITS

#: Track extent along x [m] and width along y [m] (drawn floor; wider than the lanes: a dash
#: drifts ~3 m sideways over 100 m, since the running policy has no heading command).
TRACK_X = (-10.0, 130.0)
TRACK_WIDTH = 30.0
#: Start and finish line positions along x [m].
START_X = 0.0
FINISH_X = 100.0
#: Lane width [m] (standard athletics lane).
LANE_WIDTH = 1.22
#: Number of lanes drawn (odd, so that the robot at y = 0 runs in the middle of a lane).
N_LANES = 11
#: Name of the camera that follows the pelvis.
TRACK_CAMERA = "track"

_LINE_H = 0.0005  # half-thickness of painted lines [m]


def floor_xml(scene: bool) -> str:
    """World-body XML for the floor (named ``floor``), plus track markings if ``scene``."""
    cx = 0.5 * (TRACK_X[0] + TRACK_X[1])
    hx = 0.5 * (TRACK_X[1] - TRACK_X[0])
    hy = 0.5 * TRACK_WIDTH
    mat = ' material="track"' if scene else ' rgba="0.45 0.47 0.5 1"'
    bits = f'contype="{FLOOR_BITS[0]}" conaffinity="{FLOOR_BITS[1]}"'
    out = [
        f'<geom name="{FLOOR_GEOM}" type="plane" pos="{cx} 0 0" size="{hx} {hy} 0.1" {bits} '
        f'condim="3" friction="1 0.005 0.0001" solref="0.005 1"{mat}/>',
        '<light name="sun" pos="0 0 6" dir="0.3 0.2 -1" directional="true" castshadow="true" '
        'diffuse="0.8 0.8 0.8" specular="0.2 0.2 0.2"/>',
    ]
    if not scene:
        return "\n".join(out)
    y0 = -0.5 * LANE_WIDTH * N_LANES
    for name, x in (("start-line", START_X), ("finish-line", FINISH_X)):
        out.append(
            f'<geom name="{name}" class="marking" type="box" pos="{x} 0 {_LINE_H}" '
            f'size="0.05 {-y0:.4f} {_LINE_H}" rgba="1 1 1 1"/>'
        )
    for k in range(N_LANES + 1):
        y = y0 + k * LANE_WIDTH
        out.append(
            f'<geom name="lane-line-{k}" class="marking" type="box" pos="{cx} {y:.4f} '
            f'{_LINE_H}" size="{hx} 0.025 {_LINE_H}" rgba="0.95 0.95 0.95 1"/>'
        )
    for x in range(10, 100, 10):  # 10 m marks in the middle of lane centres
        out.append(
            f'<geom name="mark-{x}m" class="marking" type="box" pos="{x} 0 {_LINE_H}" '
            f'size="0.025 {-y0:.4f} {_LINE_H}" rgba="0.9 0.9 0.9 0.5"/>'
        )
    return "\n".join(out)


def assets_xml(scene: bool) -> str:
    """Asset, visual and default XML needed by :func:`floor_xml` (textures only if ``scene``)."""
    visual = (
        "<visual>"
        '<global offwidth="1280" offheight="720" azimuth="90" elevation="-15"/>'
        '<quality shadowsize="4096"/>'
        '<headlight ambient="0.35 0.35 0.35" diffuse="0.4 0.4 0.4" specular="0.1 0.1 0.1"/>'
        '<map znear="0.01" zfar="300"/>'
        "</visual>"
    )
    if not scene:
        return visual
    return visual + (
        "<asset>"
        '<texture name="sky" type="skybox" builtin="gradient" rgb1="0.55 0.72 0.92" '
        'rgb2="0.12 0.2 0.35" width="512" height="512"/>'
        '<texture name="track" type="2d" builtin="checker" rgb1="0.72 0.26 0.2" '
        'rgb2="0.68 0.24 0.18" width="512" height="512" mark="edge" markrgb="0.78 0.3 0.24"/>'
        '<material name="track" texture="track" texrepeat="70 5" reflectance="0.05"/>'
        "</asset>"
    )


def camera_xml() -> str:
    """Camera to put in the pelvis body: side view that follows the robot's centre of mass."""
    return (
        f'<camera name="{TRACK_CAMERA}" mode="trackcom" pos="0.3 -3.2 0.25" '
        'xyaxes="1 0 0 0 0.1 1" fovy="50"/>'
    )
