"""A small textured box room with a movable "head" body, for sensor tests and the rendering benchmark.

This is not a benchmark scene (scenes/ builds those) and not the robot (robots/ builds that): it is the
smallest honest world in which the rig's geometry, IMU and speed can be measured with real rendering.
"""

from __future__ import annotations

import mujoco
import numpy as np

from harness.spec import PHYSICS_RATE_HZ

HEAD = "head"
# The head body frame of the pendulum modes sits at the bob, the pivot this far above it (m).
PENDULUM_LENGTH_M = 0.3


def _texture_rgb(rng: np.random.Generator, size: int = 256) -> np.ndarray:
    """Multi-scale value noise between two random colours, full contrast: corners and blobs at many
    scales, as ORB and block matching need."""
    img = np.zeros((size, size), dtype=np.float64)
    for cells, weight in ((4, 0.35), (16, 0.35), (64, 0.3)):
        grid = rng.random((cells, cells))
        img += weight * np.kron(grid, np.ones((size // cells, size // cells)))
    img = (img - img.min()) / max(np.ptp(img), 1e-9)
    c1, c2 = rng.random(3) * 0.4 + 0.6, rng.random(3) * 0.3
    rgb = c1[None, None, :] * img[..., None] + c2[None, None, :] * (1.0 - img[..., None])
    return np.clip(rgb * 255.0, 0, 255).astype(np.uint8)


# Long (72 lines): a test scene written as one MJCF builder, geometry top to bottom.
def box_room_spec(n_boxes: int = 30, seed: int = 0, head: str = "mocap", n_textures: int = 8,
                  walls: bool = True) -> mujoco.MjSpec:
    """A 10 m x 10 m room with textured walls and floor, `n_boxes` textured boxes and a "head" body.

    head: "mocap" (the caller poses it with data.mocap_pos/quat), "fixed" (welded at 1.5 m),
    "ball" (a spherical pendulum: the head swings on a ball joint PENDULUM_LENGTH_M below its pivot) or
    "hinge" (the same on a hinge about world y). The head frame is x forward, y left, z up; the head
    starts at (0, 0, 1.5) facing +x. Physics at PHYSICS_RATE_HZ. Lights cast no shadows.
    walls=False leaves out walls and ceiling (boxes on a floor under an empty sky).
    """
    rng = np.random.default_rng([seed, 7001])
    spec = mujoco.MjSpec()
    spec.option.timestep = 1.0 / PHYSICS_RATE_HZ
    spec.visual.headlight.ambient = [0.45, 0.45, 0.45]
    spec.visual.headlight.diffuse = [0.45, 0.45, 0.45]
    spec.stat.extent = 10.0  # fixes znear/zfar scaling independently of what is in the room
    spec.stat.center = [0.0, 0.0, 1.0]

    role = int(mujoco.mjtTextureRole.mjTEXROLE_RGB)
    # Cube textures for boxes (MuJoCo maps a 2D texture on a box only onto its z faces); a 2D texture,
    # repeated, for the floor plane and the ceiling.
    for i in range(n_textures):
        tex = spec.add_texture(name=f"tex{i}", type=mujoco.mjtTexture.mjTEXTURE_CUBE, width=256, height=256, nchannel=3)
        tex.data = _texture_rgb(rng).tobytes()
        mat = spec.add_material(name=f"mat{i}")
        mat.textures[role] = f"tex{i}"
    tex = spec.add_texture(name="tex_floor", type=mujoco.mjtTexture.mjTEXTURE_2D, width=256, height=256, nchannel=3)
    tex.data = _texture_rgb(rng).tobytes()
    mat = spec.add_material(name="mat_floor", texrepeat=[1.0, 1.0], texuniform=True)
    mat.textures[role] = "tex_floor"

    wb = spec.worldbody
    box = mujoco.mjtGeom.mjGEOM_BOX
    wb.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[5.0, 5.0, 0.1], material="mat_floor")
    panel = 0
    for along in np.arange(-4.5, 5.0, 1.0) if walls else ():  # 1 m wall panels, so each keeps its texture's detail
        for pos in ([5.05, along, 1.5], [-5.05, along, 1.5], [along, 5.05, 1.5], [along, -5.05, 1.5]):
            size = [0.05, 0.5, 1.5] if abs(pos[0]) > 5.0 else [0.5, 0.05, 1.5]
            wb.add_geom(name=f"wall{panel}", type=box, size=size, pos=pos, material=f"mat{panel % n_textures}")
            panel += 1
    if walls:
        wb.add_geom(name="ceiling", type=box, size=[5.0, 5.0, 0.05], pos=[0, 0, 3.05], material="mat_floor")
    for k in range(n_boxes):
        while True:  # keep a 1.2 m clearing around the head's start
            xy = rng.uniform(-4.5, 4.5, size=2)
            if np.linalg.norm(xy) > 1.2:
                break
        half = rng.uniform(0.1, 0.5, size=3)
        z = half[2] + (rng.uniform(0.0, 1.2) if rng.random() < 0.3 else 0.0)
        yaw = rng.uniform(0, np.pi)
        wb.add_geom(
            name=f"box{k}", type=box, size=half, pos=[xy[0], xy[1], z],
            quat=[np.cos(yaw / 2), 0, 0, np.sin(yaw / 2)], material=f"mat{rng.integers(0, n_textures)}",
        )
    for k, pos in enumerate(([2.0, 2.0, 2.9], [-2.0, -2.0, 2.9], [2.0, -2.0, 2.9], [-2.0, 2.0, 2.9])):
        wb.add_light(name=f"light{k}", pos=pos, dir=[0, 0, -1], diffuse=[0.3, 0.3, 0.3], castshadow=False)

    p_head = np.array([0.0, 0.0, 1.5])
    if head == "mocap":
        hb = wb.add_body(name=HEAD, pos=p_head, mocap=True)
    elif head == "fixed":
        hb = wb.add_body(name=HEAD, pos=p_head)
    elif head in ("ball", "hinge"):
        hb = wb.add_body(name=HEAD, pos=p_head)
        jtype = mujoco.mjtJoint.mjJNT_BALL if head == "ball" else mujoco.mjtJoint.mjJNT_HINGE
        hb.add_joint(name="head_pivot", type=jtype, pos=[0, 0, PENDULUM_LENGTH_M], axis=[0, 1, 0], damping=0.0)
    else:
        raise ValueError(f"box_room_spec: head must be mocap, fixed, ball or hinge, got {head!r}")
    # Visual group 3 is hidden by default, so the head's own geom never blocks its cameras.
    hb.add_geom(name="head_geom", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.05, 0, 0], mass=2.0,
                group=3, contype=0, conaffinity=0)
    return spec


def build_demo_rig(rig, head: str = "mocap", n_boxes: int = 30, seed: int = 0,
                   mount_pos_head: tuple = (0.05, 0.04, 0.0), walls: bool = True):
    """Compile the box room with the rig mounted on its head: returns (model, data, mount), data after
    mj_forward."""
    from harness.sim.rig import mount_rig

    spec = box_room_spec(n_boxes=n_boxes, seed=seed, head=head, walls=walls)
    mount = mount_rig(spec, HEAD, mount_pos_head, rig)
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    return model, data, mount


def run_suite(model, data, suite, n_steps: int, frames: bool = True) -> tuple[list, list]:
    """Step physics n_steps times driving `suite` as the episode loop does; returns
    (imu: [(ImuSample, gt)], frames: [(Frame, gt)]) in time order (frames only if `frames`)."""
    imu, captured = [], []
    for k in range(1, n_steps + 1):
        mujoco.mj_step(model, data)
        suite.on_physics_step(data)
        if suite.imu_due(k):
            imu.append(suite.sample_imu(data))
        if frames and suite.frame_due(k):
            captured.append(suite.capture_frame(data, index=len(captured)))
    return imu, captured
