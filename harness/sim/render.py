"""Offscreen rendering of the head rig: one GL context, the low-level MuJoCo calls, RGB and depth from
the same pass (FACTS.md: about twice the mujoco.Renderer class's speed on llvmpipe)."""

from __future__ import annotations

import time

import mujoco
import numpy as np

from harness.sim.rig import RigMount, _obj_id
from harness.spec import RigConfig
from harness.types import STREAM_DEPTH, STREAM_LEFT, STREAM_RIGHT

CAMERA_STREAMS = frozenset({STREAM_LEFT, STREAM_RIGHT, STREAM_DEPTH})


def depth_buffer_to_metres(raw: np.ndarray, model: mujoco.MjModel) -> np.ndarray:
    """Reversed-Z depth buffer (1 at znear, 0 at zfar, MuJoCo's mjDEPTH_ZEROFAR) -> planar z-depth in
    metres, as mujoco.Renderer converts it (znear/zfar scaled by the model extent, float32 projection
    constants, float64 arithmetic). The far plane (nothing hit) becomes 0 = no return."""
    extent = model.stat.extent
    znear = np.float32(model.vis.map.znear * extent)
    zfar = np.float32(model.vis.map.zfar * extent)
    c = -(zfar + znear) / (zfar - znear)
    d = -(np.float32(2) * zfar * znear) / (zfar - znear)
    c = np.float32(-0.5) * c - np.float32(0.5)
    d = np.float32(-0.5) * d
    raw64 = raw.astype(np.float64)
    with np.errstate(divide="ignore"):
        z = d / (raw64 + c)
    z = z.astype(np.float32)
    z[raw <= 0.0] = 0.0  # far plane: no return
    return z


def _bilinear_mipmaps(ctx: mujoco.MjrContext) -> None:
    """Sample each texture from one mipmap level (GL_LINEAR_MIPMAP_NEAREST) instead of blending two
    (MuJoCo's trilinear default): on the software renderer texturing is most of a frame's cost, and this
    saves about 15 % of it for a change of 0.3 grey levels on average. Needs the context current."""
    from OpenGL import GL

    for i in range(ctx.ntexture):
        target = GL.GL_TEXTURE_2D if int(ctx.textureType[i]) == mujoco.mjtTexture.mjTEXTURE_2D else GL.GL_TEXTURE_CUBE_MAP
        GL.glBindTexture(target, int(ctx.texture[i]))
        GL.glTexParameteri(target, GL.GL_TEXTURE_MIN_FILTER, GL.GL_LINEAR_MIPMAP_NEAREST)
        GL.glBindTexture(target, 0)


class RigRenderer:
    """Renders the rig's streams. streams: a subset of {"left", "right", "depth"}; only those are drawn
    and read. The left pass yields left RGB and depth together; the right camera reuses the scene and
    only moves the camera (mjv_updateCamera), so stereo costs one extra draw, not a second scene update.

    Side effects on the model (needed for speed, harmless for physics): light shadows off,
    offscreen multisampling off, offscreen buffer at least the image size.
    """

    def __init__(self, model: mujoco.MjModel, mount: RigMount, rig: RigConfig, streams: frozenset[str]):
        streams = frozenset(streams) & CAMERA_STREAMS
        if not streams:
            raise ValueError("RigRenderer: no camera stream asked for (expected some of left, right, depth)")
        self.streams = streams
        self.model = model
        self.width, self.height = rig.camera.width, rig.camera.height
        model.light_castshadow[:] = 0
        model.vis.quality.offsamples = 0
        model.vis.global_.offwidth = max(model.vis.global_.offwidth, self.width)
        model.vis.global_.offheight = max(model.vis.global_.offheight, self.height)

        self._gl = mujoco.GLContext(self.width, self.height)
        self._gl.make_current()
        self._ctx = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_150.value)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN.value, self._ctx)
        self._ctx.readDepthMap = mujoco.mjtDepthMap.mjDEPTH_ZEROFAR  # reversed Z: float precision far out
        _bilinear_mipmaps(self._ctx)
        self._scene = mujoco.MjvScene(model, maxgeom=max(1000, 2 * model.ngeom + 100))
        self._opt = mujoco.MjvOption()
        self._opt.sitegroup[:] = 0  # sites are markers, not things a camera sees (geom groups 3-5 stay hidden too)
        self._scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0  # with the lights' castshadow off: no shadow pass
        self._rect = mujoco.MjrRect(0, 0, self.width, self.height)
        self._cams = {}
        for key, name in (("left", mount.left_cam), ("right", mount.right_cam)):
            cam = mujoco.MjvCamera()
            cam.type = mujoco.mjtCamera.mjCAMERA_FIXED
            cam.fixedcamid = _obj_id(model, mujoco.mjtObj.mjOBJ_CAMERA, name)
            self._cams[key] = cam
        self._rgb = np.empty((self.height, self.width, 3), dtype=np.uint8)
        self._raw_depth = np.empty((self.height, self.width), dtype=np.float32)

    def render(self, data: mujoco.MjData) -> dict[str, np.ndarray]:
        """{"left": HxWx3 uint8 RGB, "right": ..., "depth": HxW float32 planar depth in metres, 0 where
        nothing was hit}, each only if asked for; images top row first. Uses data's current kinematics."""
        if self._ctx is None:
            raise RuntimeError("RigRenderer.render called after close()")
        self._gl.make_current()
        out: dict[str, np.ndarray] = {}
        want_left_pass = STREAM_LEFT in self.streams or STREAM_DEPTH in self.streams
        mujoco.mjv_updateScene(
            self.model, data, self._opt, None, self._cams["left" if want_left_pass else "right"],
            mujoco.mjtCatBit.mjCAT_ALL.value, self._scene,
        )
        if want_left_pass:
            mujoco.mjr_render(self._rect, self._scene, self._ctx)
            rgb = self._rgb if STREAM_LEFT in self.streams else None
            depth = self._raw_depth if STREAM_DEPTH in self.streams else None
            mujoco.mjr_readPixels(rgb, depth, self._rect, self._ctx)
            if rgb is not None:
                out["left"] = np.flipud(rgb).copy()  # GL reads bottom row first
            if depth is not None:
                out["depth"] = depth_buffer_to_metres(np.flipud(depth), self.model)
        if STREAM_RIGHT in self.streams:
            if want_left_pass:
                mujoco.mjv_updateCamera(self.model, data, self._cams["right"], self._scene)
            mujoco.mjr_render(self._rect, self._scene, self._ctx)
            mujoco.mjr_readPixels(self._rgb, None, self._rect, self._ctx)
            out["right"] = np.flipud(self._rgb).copy()
        return out

    def close(self) -> None:
        if self._ctx is not None:
            self._ctx.free()
            self._ctx = None
        if self._gl is not None:
            self._gl.free()
            self._gl = None

    def __enter__(self) -> "RigRenderer":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:  # interpreter shutdown: the GL library may already be gone
            pass


def bench_render(
    width: int = 640,
    height: int = 480,
    n_frames: int = 60,
    n_boxes: int = 30,
    configs: tuple[tuple[str, ...], ...] = (("left", "depth"), ("left", "depth", "right")),
    noise: bool = True,
    seed: int = 0,
    walls: bool = True,
) -> dict:
    """One-core rig frames/s in the textured box room, per stream set, raw and with the noise models.

    Returns {"<streams joined by +>": {"raw_fps": ..., "noisy_fps": ..., "raw_fps_cpu": ...,
    "noisy_fps_cpu": ...}, "width":..., "height":...}; *_fps are frames per wall-clock second, *_fps_cpu
    frames per CPU-second of this process (with LP_NUM_THREADS=1: the one-core figure even on a busy host).
    raw: render only; noisy: render plus CameraNoiseModel (read noise, depth noise and dropouts, and
    motion blur at a 1 rad/s head turn). The head turns between frames so every frame differs.
    walls: the closed room (walls and ceiling fill the view, the harder case) or boxes on a floor.
    llvmpipe uses LP_NUM_THREADS threads (default: all cores); set LP_NUM_THREADS=1 for one core.
    """
    import cv2

    from harness.sim.demo_scene import HEAD, box_room_spec
    from harness.sim.rig import mount_rig
    from harness.sim.sensors import CameraNoiseModel

    cv2.setNumThreads(1)
    rig = RigConfig(camera={"width": width, "height": height})
    result: dict = {"width": width, "height": height, "n_frames": n_frames, "n_boxes": n_boxes, "walls": walls}
    for streams in configs:
        spec = box_room_spec(n_boxes=n_boxes, seed=seed, head="mocap", walls=walls)
        mount = mount_rig(spec, HEAD, (0.05, 0.04, 0.0), rig)
        model = spec.compile()
        data = mujoco.MjData(model)
        renderer = RigRenderer(model, mount, rig, frozenset(streams))
        from harness.sim.rig import intrinsics_of

        K = intrinsics_of(model, mount.left_cam, width, height)
        noise_model = CameraNoiseModel(
            rig.camera_noise, K, *(np.random.default_rng([seed, i]) for i in (1, 2, 3))
        )
        omega = np.array([0.1, 1.0, 0.2])  # rad/s in the optical frame: a brisk head turn
        timings = {}
        for label in ("raw", "noisy") if noise else ("raw",):
            renderer.render(data)  # warm-up
            t0, c0 = time.perf_counter(), time.process_time()
            for i in range(n_frames):
                yaw = 0.02 * i
                data.mocap_quat[0] = [np.cos(yaw / 2), 0, 0, np.sin(yaw / 2)]
                mujoco.mj_kinematics(model, data)
                mujoco.mj_camlight(model, data)
                images = renderer.render(data)
                if label == "noisy":
                    noise_model.apply(images, omega)
            timings[f"{label}_fps"] = n_frames / (time.perf_counter() - t0)
            # frames per CPU-second of this process (all its threads): robust to other load on the host
            timings[f"{label}_fps_cpu"] = n_frames / (time.process_time() - c0)
        renderer.close()
        result["+".join(streams)] = timings
    return result


if __name__ == "__main__":
    import json

    print(json.dumps(bench_render(), indent=2))
