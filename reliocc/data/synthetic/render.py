"""Render the camera frames of the world: exact ray casting, textures, Lambertian light, shadows, sky, sensor.

Both KITTI colour cameras (2 left, 3 right) are rendered from one per-sequence ``Renderer`` (shadow
map, lookup tables, vignette, each camera's ray directions in the velodyne frame) and, per frame,
one set of actors and actor shadows; each camera has its own sensor-noise generator. The camera
rotates with the car (heading, pitch, roll): its rays are the velodyne-frame rays turned by the
frame's pose.

Radiance is computed in linear RGB: albedo x (sun x max(0, n . s) x lit + ambient x sky visibility),
with ``lit`` from a sun shadow map (an orthographic depth map along the sun direction), a little
aerial haze, and a sky of horizon-to-zenith gradient, sun glow and procedural clouds. The camera
applies the frame's exposure, vignetting, gamma 2.2 and Gaussian sensor noise, then rounds to 8 bits.
Depth is the exact distance along each pixel's ray to the first surface (inf for sky). Powers and
exponentials go through ``exactmath``, so the bytes are the same on every CPU.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from reliocc.classes import RAW_ID
from reliocc.data.semantickitti import Calib
from reliocc.data.synthetic import exactmath as em
from reliocc.data.synthetic import transforms as tf
from reliocc.data.synthetic.boxes import BoxSet
from reliocc.data.synthetic.raycast import OrthoView, Rays, cast, rays_for, surface
from reliocc.data.synthetic.rig import CAMERA_IDS, camera_view
from reliocc.data.synthetic.textures import albedo, fbm
from reliocc.data.synthetic.world import Lighting, World

__all__ = ["ShadowMap", "Renderer", "render_frame", "sky_radiance", "TILE_FLAG"]

TILE_FLAG = -1.0
"""``params[:, 3] <= TILE_FLAG``: a ground tile; its texture coordinates are the street's (s, d), and
``TILE_FLAG - params[:, 3]`` is how high it stands above the ground next to it (``ground``)."""
_PAINT_ALBEDO = np.array([0.62, 0.62, 0.60])
_SHADOW_REACH_M = 75.0
_SHADOW_RESOLUTION_M = 0.3
_HAZE_M = 700.0
_GAMMA = em.power(np.linspace(0.0, 1.0, 1 << 16), 1 / 2.2).astype(np.float32)
"""Display value of a linear value in [0, 1] on 65536 steps (a lookup instead of a power per pixel)."""
_FLOOR_ALBEDO = np.array([0.09, 0.11, 0.05])


@dataclass(frozen=True, slots=True, kw_only=True)
class ShadowMap:
    """Distance along the sun's rays to the first occluder, on a grid of origins on a plane above the scene."""

    view: OrthoView
    t: np.ndarray
    rays: Rays

    @staticmethod
    def static(world: World, region: tuple[float, float, float, float] | None = None) -> ShadowMap:
        """The shadow map of the static boxes over ``region`` (x0, y0, x1, y1; default: the world's bounds)."""
        sun = world.lighting.sun
        x0, y0, x1, y1 = world.bounds if region is None else region
        z_ref = float(np.median(world.poses[:, 2, 3])) - 1.7
        top = z_ref + 40.0
        res = _SHADOW_RESOLUTION_M
        width = int(np.ceil((x1 - x0) / res)) + 1
        height = int(np.ceil((y1 - y0) / res)) + 1
        # origins on a plane 40 m above the drive, shifted towards the sun so that their rays land on the region
        shift = np.array([sun[0], sun[1], 0.0]) * (40.0 / max(float(sun[2]), 0.05))
        view = OrthoView(base=np.array([x0, y0, top]) + shift, du=np.array([res, 0, 0.0]), dv=np.array([0, res, 0.0]),
                         direction=-sun, width=width, height=height)
        rays = rays_for(view)
        return ShadowMap(view=view, t=cast(view, world.static, rays=rays).t, rays=rays)

    def with_boxes(self, boxes: BoxSet) -> ShadowMap:
        """This map with ``boxes`` (e.g. the actors of one frame) added."""
        if len(boxes) == 0:
            return self
        t = cast(self.view, boxes, initial_t=self.t, rays=self.rays).t
        return ShadowMap(view=self.view, t=t, rays=self.rays)

    def lit(self, points: np.ndarray, normals: np.ndarray, bias: float = 0.12) -> np.ndarray:
        """1 where the sun reaches ``points`` (N, 3), 0 in shadow."""
        p = points + 0.06 * normals
        u, v, t = self.view.project(p)
        iu, iv = np.rint(u).astype(np.int64), np.rint(v).astype(np.int64)
        inside = (iu >= 0) & (iu < self.view.width) & (iv >= 0) & (iv < self.view.height)
        out = np.ones(points.shape[0])
        occluder = self.t[iv[inside], iu[inside]]
        out[inside] = (occluder >= t[inside] - bias).astype(np.float64)
        return out


def sky_radiance(dirs: np.ndarray, light: Lighting, seed: int) -> np.ndarray:
    """Linear radiance (N, 3) of the sky seen along unit directions (N, 3)."""
    up = np.clip(dirs[:, 2], 0.0, 1.0)
    g = np.sqrt(up)[:, None]
    display = light.sky_horizon * (1 - g) + light.sky_zenith * g
    cosang = np.clip(dirs[:, 0] * light.sun[0] + dirs[:, 1] * light.sun[1] + dirs[:, 2] * light.sun[2], 0.0, 1.0)
    c2 = cosang * cosang
    c8 = (c2 * c2) * (c2 * c2)
    glow = (c8 * c8) * c8                                   # cos^24
    display = display + 0.18 * (light.sun_rgb / light.sun_rgb.max()) * glow[:, None]
    with np.errstate(divide="ignore", invalid="ignore"):
        cx = dirs[:, 0] / np.maximum(dirs[:, 2], 0.02)
        cy = dirs[:, 1] / np.maximum(dirs[:, 2], 0.02)
    clouds = fbm(cx * 1.5, cy * 1.5, seed, 3)
    density = np.clip((clouds - (1.0 - light.cloud_cover)) * 2.5, 0.0, 1.0) * np.clip(up * 8.0, 0.0, 1.0)
    cloud_colour = np.clip(light.sky_horizon * 1.1, 0, 1)
    display = display * (1 - density[:, None]) + cloud_colour * density[:, None]
    return em.power(np.clip(display, 0, 1), 2.2) / light.exposure


@dataclass(frozen=True, slots=True, kw_only=True)
class Renderer:
    """What stays the same for every frame of a sequence, shared by its cameras: the world, its shadow
    map, the vignette, and each camera's unit ray directions in the velodyne frame (H, W, 3).
    """

    world: World
    calib: Calib
    width: int
    height: int
    shadows: ShadowMap
    vignette: np.ndarray
    camera_dirs: dict[int, np.ndarray]

    @staticmethod
    def for_world(world: World, calib: Calib, width: int, height: int, cameras: tuple[int, ...] = CAMERA_IDS,
                  frames: tuple[int, int] | None = None) -> Renderer:
        """Precompute a sequence once for ``cameras`` (KITTI ids: 2 left, 3 right); ``frames`` [a, b) to be rendered
        limits the shadow map to what their cameras see."""
        vv, uu = np.mgrid[0:height, 0:width]
        r2 = ((uu - width / 2) / (width / 2)) ** 2 + ((vv - height / 2) / (width / 2)) ** 2
        a, b = (0, world.poses.shape[0]) if frames is None else frames
        xy = world.poses[a:b, :2, 3]
        reach = _SHADOW_REACH_M
        x0, y0, x1, y1 = world.bounds
        region = (max(x0, float(xy[:, 0].min()) - reach), max(y0, float(xy[:, 1].min()) - reach),
                  min(x1, float(xy[:, 0].max()) + reach), min(y1, float(xy[:, 1].max()) + reach))
        eye = np.eye(4)
        return Renderer(
            world=world, calib=calib, width=width, height=height, shadows=ShadowMap.static(world, region),
            camera_dirs={c: camera_view(calib, eye, width, height, camera=c).directions() for c in cameras},
            vignette=(1.0 - 0.22 * r2)[..., None].astype(np.float32),
        )

    def render(self, frame: int, rng: np.random.Generator, *, camera: int = 2) -> tuple[np.ndarray, np.ndarray]:
        """Render ``frame`` of ``camera``: (H, W, 3) uint8 RGB image and (H, W) float64 metres along the ray (inf = sky).

        ``rng`` draws only the sensor noise; the scene and its light come from the world.
        """
        return self.render_cameras(frame, {camera: rng})[camera]

    def render_cameras(self, frame: int, rngs: Mapping[int, np.random.Generator]
                       ) -> dict[int, tuple[np.ndarray, np.ndarray]]:
        """Render ``frame`` for each camera of ``rngs`` (camera id -> its sensor-noise generator).

        The frame's actors and their sun shadows are computed once for all cameras.
        Returns camera id -> ((H, W, 3) uint8 RGB, (H, W) float64 metres along that camera's rays).
        """
        scene = _frame_scene(self, frame)
        out = {}
        for camera, rng in rngs.items():
            radiance, depth = _radiance(self, scene, frame, camera)
            out[camera] = (_sensor(self, radiance, frame, rng), depth)
        return out

    def radiance(self, frame: int, *, camera: int = 2) -> tuple[np.ndarray, np.ndarray]:
        """Noise-free linear radiance (H, W, 3) float32 before exposure, vignetting and gamma, and depth (H, W) m."""
        return _radiance(self, _frame_scene(self, frame), frame, camera)


def render_frame(world: World, frame: int, calib: Calib, width: int, height: int, *,
                 rng: np.random.Generator, camera: int = 2) -> tuple[np.ndarray, np.ndarray]:
    """One frame without reuse (tests); sequences use ``Renderer.for_world(...).render_cameras``."""
    return Renderer.for_world(world, calib, width, height, cameras=(camera,),
                              frames=(frame, frame + 1)).render(frame, rng, camera=camera)


@dataclass(frozen=True, slots=True)
class _FrameScene:
    """What every camera of one frame sees: all boxes, the actors, and the shadow map with the actors."""

    boxes: BoxSet
    dynamic: BoxSet
    shadows: ShadowMap


def _frame_scene(r: Renderer, frame: int) -> _FrameScene:
    dynamic = r.world.dynamic_at(frame)
    return _FrameScene(boxes=BoxSet.concat([r.world.static, dynamic]), dynamic=dynamic,
                       shadows=r.shadows.with_boxes(dynamic))


def _texture_points(boxes: BoxSet, index: np.ndarray, local: np.ndarray) -> np.ndarray:
    """Texture coordinates (N, 3): box-local points, or for ground tiles the street's (s, d) and the local height."""
    p = local.copy()
    tile = boxes.params[index, 3] <= TILE_FLAG
    if tile.any():
        prm = boxes.params[index[tile]].astype(np.float64)
        p[tile, 0] = prm[:, 0] + local[tile, 0]
        p[tile, 1] = prm[:, 1] + local[tile, 1]
    return p


def _radiance(r: Renderer, scene: _FrameScene, frame: int, camera: int) -> tuple[np.ndarray, np.ndarray]:
    """Linear radiance (H, W, 3) float32 and ray length (H, W) float64 (inf = sky) of one camera."""
    world, width, height = r.world, r.width, r.height
    pose = world.poses[frame]
    view = camera_view(r.calib, pose, width, height, camera=camera)
    boxes = scene.boxes
    dirs = tf.apply_rotation(pose[:3, :3], r.camera_dirs[camera])
    rays = rays_for(view, dirs)
    hit = cast(view, boxes, floor_z=world.floor_z, rays=rays)
    light = world.lighting
    radiance = np.empty((height, width, 3), dtype=np.float32)
    solid = np.isfinite(hit.t)
    surf = surface(hit, boxes, solid)
    idx = surf.index
    on_box = idx >= 0
    alb = np.tile(_FLOOR_ALBEDO, (idx.size, 1))
    bi = idx[on_box]
    tex = _texture_points(boxes, bi, surf.local[on_box])
    a_box = albedo(boxes.material[bi], boxes.colour[bi], tex, surf.axis[on_box].astype(np.int64), boxes.seed[bi],
                   boxes.params[bi])
    # road paint on the top faces of road and parking tiles, in the street's (s, d)
    paintable = ((boxes.raw[bi] == RAW_ID["road"]) | (boxes.raw[bi] == RAW_ID["parking"])) & (surf.axis[on_box] == 2) \
        & (surf.sign[on_box] > 0) & (boxes.params[bi, 3] <= TILE_FLAG)
    if paintable.any():
        street_of = boxes.params[bi, 2].astype(np.int64)
        painted = np.zeros(bi.size, dtype=bool)
        for k, marks in enumerate(world.markings):
            m = paintable & (street_of == k)
            if m.any():
                painted[m] = marks.painted(tex[m, 0], tex[m, 1])
        if painted.any():
            a_box[painted] = _PAINT_ALBEDO * (0.85 + 0.15 * fbm(tex[painted, 0] * 3, tex[painted, 1] * 3, 7, 1))[:, None]
    alb[on_box] = a_box
    n = surf.normal
    p = surf.points
    lit = scene.shadows.lit(p, n)
    ndotl = np.clip(n[:, 0] * light.sun[0] + n[:, 1] * light.sun[1] + n[:, 2] * light.sun[2], 0.0, 1.0) * lit
    sky_vis = 0.55 + 0.45 * n[:, 2]
    rad = alb * (light.sun_rgb * ndotl[:, None] + light.ambient_rgb * sky_vis[:, None])
    dist = hit.t[solid]
    haze = em.exp(-dist / _HAZE_M)[:, None]
    horizon = em.power(light.sky_horizon, 2.2) / light.exposure
    radiance[solid] = rad * haze + horizon * (1 - haze)
    sky = ~solid
    radiance[sky] = sky_radiance(dirs[sky], light, world.sky_seed)
    return radiance, hit.t


def _sensor(r: Renderer, radiance: np.ndarray, frame: int, rng: np.random.Generator) -> np.ndarray:
    """The camera: exposure, vignetting, gamma 2.2, Gaussian noise drawn from ``rng``, 8 bits -> (H, W, 3) uint8."""
    light = r.world.lighting
    exposure = light.exposure_at(frame)
    linear = np.clip(radiance * np.float32(exposure) * r.vignette, 0.0, 1.0)
    display = _GAMMA[(linear * (_GAMMA.size - 1)).astype(np.int64)]
    display += rng.standard_normal(display.shape, dtype=np.float32) * np.float32(light.noise_sigma)
    return np.clip(np.rint(display * 255.0), 0, 255).astype(np.uint8)
