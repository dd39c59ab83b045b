"""Offscreen rendering of the head rig: one GL context, the low-level MuJoCo calls, RGB and depth from
the same pass (FACTS.md: about twice the mujoco.Renderer class's speed on llvmpipe)."""

from __future__ import annotations

import time

import cv2
import mujoco
import numpy as np

from harness.sim.rig import RigMount, _obj_id
from harness.spec import RigConfig
from harness.types import STREAM_DEPTH, STREAM_LEFT, STREAM_RIGHT

CAMERA_STREAMS = frozenset({STREAM_LEFT, STREAM_RIGHT, STREAM_DEPTH})


def depth_buffer_to_metres(raw: np.ndarray, model: mujoco.MjModel) -> np.ndarray:
    """Reversed-Z depth buffer (1 at znear, 0 at zfar, MuJoCo's mjDEPTH_ZEROFAR) -> planar z-depth in
    metres, float32, as mujoco.Renderer converts it (znear/zfar scaled by the model extent, float32
    projection constants). The far plane (nothing hit) becomes 0 = no return. raw may be a flipped view."""
    extent = model.stat.extent
    znear = np.float32(model.vis.map.znear * extent)
    zfar = np.float32(model.vis.map.zfar * extent)
    c = -(zfar + znear) / (zfar - znear)
    d = -(np.float32(2) * zfar * znear) / (zfar - znear)
    c = np.float32(-0.5) * c - np.float32(0.5)
    d = np.float32(-0.5) * d
    z = np.empty(raw.shape, dtype=np.float32)
    # float32 throughout: 1e-7 relative (0.5 um at 5 m), far below the sensor's 1 mm grid, and 3x faster
    np.add(raw, c, out=z)
    with np.errstate(divide="ignore"):
        np.divide(d, z, out=z)
    np.copyto(z, 0.0, where=raw <= 0.0)  # far plane: no return (a masked copy: 0.8x of z[mask] = 0)
    return z


def all_lights_directional(model: mujoco.MjModel) -> bool:
    """True when every model light is directional (the headlight always is)."""
    return bool(np.all(model.light_type == mujoco.mjtLightType.mjLIGHT_DIRECTIONAL))


def _fast_texture_filtering(ctx: mujoco.MjrContext) -> None:
    """Minify textures from the nearest texel of the nearest mipmap level (GL_NEAREST_MIPMAP_NEAREST)
    instead of MuJoCo's trilinear; magnification stays bilinear, so walls seen up close stay smooth. On
    the software renderer texturing is most of a frame's cost: measured on walking-tour frames, trilinear
    10.3 ms, bilinear-in-one-level 9.0 ms, this 7.8 ms (apartment, RGB + depth, 640x480). Where a texel
    is about a pixel (what mipmapping chooses) the nearest texel differs from the filtered value only in
    fine detail. Needs the context current."""
    from OpenGL import GL

    for i in range(ctx.ntexture):
        target = GL.GL_TEXTURE_2D if int(ctx.textureType[i]) == mujoco.mjtTexture.mjTEXTURE_2D else GL.GL_TEXTURE_CUBE_MAP
        GL.glBindTexture(target, int(ctx.texture[i]))
        GL.glTexParameteri(target, GL.GL_TEXTURE_MIN_FILTER, GL.GL_NEAREST_MIPMAP_NEAREST)
        GL.glBindTexture(target, 0)


class GeomBuffer:
    """The mjvScene's geom array as raw memory, to cull and order geoms between mjv_updateScene and
    mjr_render (the bindings expose the geoms only one wrapper at a time, far too slow per frame).

    Why: llvmpipe pays per vertex for every geom sent, visible or not, and per fragment for every
    surface drawn, hidden or not. MuJoCo draws opaque geoms in buffer order, so dropping geoms outside
    the view and drawing near ones first (the depth test then rejects what they hide before shading)
    saves both. The result is the same image up to which of two coplanar faces wins the depth test.

    The layout (mjvGeom, MuJoCo 3.x/4.x) is checked against the bindings at construction; where it
    does not match, `ok` is False and render() draws the scene as MuJoCo built it.
    """

    RECORD = 256  # sizeof(mjvGeom)
    TYPE, SIZE, POS, MAT, MODELRBOUND = 0, 40, 52, 64, 248  # byte offsets of the fields used
    LAST = 1.0e6  # sort key of geoms drawn after all others

    def __init__(self, scene: mujoco.MjvScene):
        import ctypes

        self.ok = False
        self._scene = scene
        if scene.maxgeom < 2:
            return
        g0, g1 = scene.geoms[0], scene.geoms[1]
        base = g0.pos.ctypes.data - self.POS
        layout_ok = (
            g1.pos.ctypes.data - g0.pos.ctypes.data == self.RECORD
            and g0.size.ctypes.data == base + self.SIZE
            and g0.mat.ctypes.data == base + self.MAT
        )
        if not layout_ok:
            return
        buf = (ctypes.c_uint8 * (self.RECORD * scene.maxgeom)).from_address(base)
        self._raw = np.ctypeslib.as_array(buf).reshape(scene.maxgeom, self.RECORD)
        # Scalar fields have no address in the bindings: check them by writing through the wrapper.
        saved = (g0.type, g0.modelrbound)
        g0.type, g0.modelrbound = 7, 1234.5
        self.ok = (int(self._raw[0, self.TYPE:self.TYPE + 4].view(np.int32)[0]) == 7
                   and float(self._raw[0, self.MODELRBOUND:self.MODELRBOUND + 4].view(np.float32)[0]) == 1234.5)
        g0.type, g0.modelrbound = saved
        self._f32 = self._raw.view(np.float32)  # (maxgeom, 64) float32 words

    def cull_and_sort(self, forward: np.ndarray, up: np.ndarray, pos: np.ndarray, tan_half_h: float,
                      tan_half_v: float, margin_m: float) -> int:
        """Keep the geoms whose bounding sphere (the model's rbound, grown by margin_m) meets the view
        frustum of a camera at pos looking along forward; order them near to far. Geoms without a
        model rbound (planes, decor) are always kept. Returns the number of geoms kept."""
        n = self._scene.ngeom
        if not self.ok or n == 0:
            return n
        f = self._f32[:n]
        gpos = f[:, self.POS // 4:self.POS // 4 + 3].astype(np.float64)
        rbound = f[:, self.MODELRBOUND // 4].astype(np.float64)
        right = np.cross(forward, up)
        # inward normals of the four side planes through the camera centre
        normals = np.array([
            forward * tan_half_h + right, forward * tan_half_h - right,
            forward * tan_half_v + up, forward * tan_half_v - up,
        ])
        normals /= np.linalg.norm(normals, axis=1, keepdims=True)
        rel = gpos - pos
        reach = rbound + margin_m
        inside = np.all(rel @ normals.T > -reach[:, None], axis=1) & (rel @ forward > -reach)
        keep = inside | (rbound <= 0.0)
        idx = np.flatnonzero(keep)
        # Near to far: by the distance to the box for boxes (walls are long: a sphere says little), to
        # the bounding sphere for other geoms. Last: planes and boxes the camera stands over or under
        # (floor, ceiling, rugs): they are near but seen only where nothing else is (1.34 -> 1.1
        # fragments shaded per pixel in the apartment).
        rel_k = -rel[idx]  # camera relative to each kept geom
        dist = np.sqrt(np.einsum("ij,ij->i", rel_k, rel_k)) - rbound[idx]
        dist[rbound[idx] <= 0.0] = self.LAST
        box = self._raw[idx, self.TYPE:self.TYPE + 4].view(np.int32)[:, 0] == int(mujoco.mjtGeom.mjGEOM_BOX)
        if box.any():
            rows = idx[box]
            mat = self._f32[rows, self.MAT // 4:self.MAT // 4 + 9].reshape(-1, 3, 3)
            half = np.abs(self._f32[rows, self.SIZE // 4:self.SIZE // 4 + 3])
            local = np.einsum("nji,nj->ni", mat, rel_k[box])  # mat maps geom-local to world
            outside = local - np.clip(local, -half, half)
            d_box = np.sqrt(np.einsum("ij,ij->i", outside, outside))
            over = (outside[:, 0] == 0.0) & (outside[:, 1] == 0.0) & (half[:, 2] < half[:, 0]) & (half[:, 2] < half[:, 1])
            dist[box] = np.where(over, self.LAST + d_box, d_box)
        idx = idx[np.argsort(dist, kind="stable")]
        self._raw[:idx.size] = self._raw[idx]
        self._scene.ngeom = int(idx.size)
        return int(idx.size)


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
        if all_lights_directional(model):
            # Box faces are subdivided numquads^2 times so fixed-function per-vertex lighting looks smooth
            # under spot and point lights; under directional lights a flat face is lit the same at every
            # vertex, so subdividing only adds vertex work (x2.3 of the frame in the warehouse). Must be
            # set before the MjrContext builds its display lists.
            model.vis.quality.numquads = 1
        model.vis.global_.offwidth = max(model.vis.global_.offwidth, self.width)
        model.vis.global_.offheight = max(model.vis.global_.offheight, self.height)

        self._gl = mujoco.GLContext(self.width, self.height)
        self._gl.make_current()
        self._ctx = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_150.value)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN.value, self._ctx)
        self._ctx.readDepthMap = mujoco.mjtDepthMap.mjDEPTH_ZEROFAR  # reversed Z: float precision far out
        _fast_texture_filtering(self._ctx)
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
        self._geoms = GeomBuffer(self._scene)
        left_id = self._cams["left"].fixedcamid
        self._tan_half_v = float(np.tan(np.radians(model.cam_fovy[left_id]) / 2.0))
        self._tan_half_h = self._tan_half_v * self.width / self.height
        # Cull once for both passes: a geom outside the left frustum by less than the baseline may be
        # inside the right one (same orientation, centre moved by the baseline).
        right_id = self._cams["right"].fixedcamid
        self._cull_margin_m = (float(np.linalg.norm(model.cam_pos[left_id] - model.cam_pos[right_id]))
                               if STREAM_RIGHT in streams else 0.0)
        self.geoms_drawn: int = 0  # after the last render(): how many geoms were sent to GL
        self._submitted = False  # a frame sent by submit() and not yet read by collect()

    def render(self, data: mujoco.MjData) -> dict[str, np.ndarray]:
        """{"left": HxWx3 uint8 RGB, "right": ..., "depth": HxW float32 planar depth in metres, 0 where
        nothing was hit}, each only if asked for; images top row first. Uses data's current kinematics."""
        self.submit(data)
        return self.collect()

    def submit(self, data: mujoco.MjData) -> None:
        """First half of render(): build the scene from data's kinematics, cull it and send the first
        pass to GL, which rasterizes it in its own thread (llvmpipe) while the caller goes on; data may
        change after this returns. collect() reads the images of this state."""
        if self._ctx is None:
            raise RuntimeError("RigRenderer.submit called after close()")
        if self._submitted:
            raise RuntimeError("RigRenderer.submit: the previous frame was not collected")
        self._gl.make_current()
        want_left_pass = STREAM_LEFT in self.streams or STREAM_DEPTH in self.streams
        mujoco.mjv_updateScene(
            self.model, data, self._opt, None, self._cams["left" if want_left_pass else "right"],
            mujoco.mjtCatBit.mjCAT_ALL.value, self._scene,
        )
        cam0, cam1 = self._scene.camera[0], self._scene.camera[1]  # equal for a mono view
        forward = np.add(cam0.forward, cam1.forward, dtype=np.float64)
        up = np.add(cam0.up, cam1.up, dtype=np.float64)
        self.geoms_drawn = self._geoms.cull_and_sort(
            forward / np.linalg.norm(forward), up / np.linalg.norm(up),
            np.add(cam0.pos, cam1.pos, dtype=np.float64) / 2.0,
            self._tan_half_h, self._tan_half_v, self._cull_margin_m,
        )
        mujoco.mjr_render(self._rect, self._scene, self._ctx)
        if want_left_pass and STREAM_RIGHT in self.streams:
            # the GL commands of the left pass are sent: the scene's camera may move to the right one
            # now, while data still holds this state
            mujoco.mjv_updateCamera(self.model, data, self._cams["right"], self._scene)
        self._gl_flush()  # start rasterizing now, not when the pixels are read
        self._submitted = True

    def collect(self, between=None) -> dict[str, np.ndarray]:
        """Second half of render(): read the submitted frame's images (as render() returns them).
        With stereo the right pass is drawn here; between(images) is called with the left/depth
        images while GL rasterizes it (the caller's noise step fits there)."""
        if not self._submitted:
            raise RuntimeError("RigRenderer.collect: no frame submitted")
        self._submitted = False
        self._gl.make_current()
        out: dict[str, np.ndarray] = {}
        if STREAM_LEFT in self.streams or STREAM_DEPTH in self.streams:
            rgb = self._rgb if STREAM_LEFT in self.streams else None
            depth = self._raw_depth if STREAM_DEPTH in self.streams else None
            mujoco.mjr_readPixels(rgb, depth, self._rect, self._ctx)
            if rgb is not None:
                out["left"] = cv2.flip(rgb, 0)  # GL reads bottom row first (a fresh array: callers keep it)
            if depth is not None:
                out["depth"] = depth_buffer_to_metres(np.flipud(depth), self.model)
            if STREAM_RIGHT in self.streams:
                mujoco.mjr_render(self._rect, self._scene, self._ctx)
                self._gl_flush()
            if between is not None:
                between(out)
        if STREAM_RIGHT in self.streams:
            mujoco.mjr_readPixels(self._rgb, None, self._rect, self._ctx)
            out["right"] = cv2.flip(self._rgb, 0)
        return out

    @staticmethod
    def _gl_flush() -> None:
        from OpenGL import GL

        GL.glFlush()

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
