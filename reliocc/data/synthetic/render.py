"""Render the camera frames of the world: exact ray casting, textures, Lambertian light, shadows, sky, sensor.

Both KITTI colour cameras (2 left, 3 right) are rendered from one per-sequence ``Renderer`` (shadow
map, lookup tables, vignette) and, per frame, one set of actors and actor shadows; each camera has
its own rays and its own sensor-noise generator.

Radiance is computed in linear RGB: albedo x (sun x max(0, n . s) x lit + ambient x sky visibility),
with ``lit`` from a sun shadow map (an orthographic depth map along the sun direction), a little
aerial haze, and a sky of horizon-to-zenith gradient, sun glow and procedural clouds. The camera
applies the frame's exposure, vignetting, gamma 2.2 and Gaussian sensor noise, then rounds to 8 bits.
Depth is the exact distance along each pixel's ray to the first occupied voxel (inf for sky).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from reliocc.classes import RAW_ID
from reliocc.data.semantickitti import Calib
from reliocc.data.synthetic.boxes import BoxSet
from reliocc.data.synthetic.raycast import GROUND, OrthoView, Rays, cast, hit_faces, rays_for
from reliocc.data.synthetic.rig import CAMERA_IDS, camera_view
from reliocc.data.synthetic.textures import Material, albedo, fbm
from reliocc.data.synthetic.world import Lighting, World

__all__ = ["ShadowMap", "Renderer", "render_frame"]

_GROUND_MATERIAL = {
    RAW_ID["road"]: Material.ASPHALT, RAW_ID["parking"]: Material.ASPHALT, RAW_ID["terrain"]: Material.GRASS,
    RAW_ID["other-ground"]: Material.CONCRETE, RAW_ID["sidewalk"]: Material.PAVING, RAW_ID["building"]: Material.CONCRETE,
}
_PAINT_ALBEDO = np.array([0.62, 0.62, 0.60])
_SHADOW_TOP_M = 40.0
_SHADOW_HALF_WIDTH_M = 40.0
_HAZE_M = 700.0
_GAMMA = (np.linspace(0.0, 1.0, 1 << 16) ** (1 / 2.2)).astype(np.float32)
"""Display value of a linear value in [0, 1] on 65536 steps (a lookup instead of a power per pixel)."""


@dataclass(frozen=True, slots=True, kw_only=True)
class ShadowMap:
    """Distance along the sun's rays to the first occluder, on a horizontal grid of origins at ``_SHADOW_TOP_M``."""

    view: OrthoView
    t: np.ndarray
    rays: Rays

    @staticmethod
    def static(world: World, resolution: float = 0.25) -> ShadowMap:
        """The shadow map of the static boxes (computed once per sequence)."""
        sun = world.lighting.sun
        reach = _SHADOW_TOP_M / max(sun[2], 0.05)
        x0, x1 = world.x_range
        y0, y1 = -_SHADOW_HALF_WIDTH_M, _SHADOW_HALF_WIDTH_M
        base = np.array([x0 + sun[0] * reach, y0 + sun[1] * reach, _SHADOW_TOP_M])
        width = int(np.ceil((x1 - x0) / resolution)) + 1
        height = int(np.ceil((y1 - y0) / resolution)) + 1
        view = OrthoView(base=base, du=np.array([resolution, 0, 0.0]), dv=np.array([0, resolution, 0.0]),
                         direction=-sun, width=width, height=height)
        rays = rays_for(view)
        return ShadowMap(view=view, t=cast(view, world.static, world.step, rays=rays).t, rays=rays)

    def with_boxes(self, boxes: BoxSet, step: float) -> ShadowMap:
        """This map with ``boxes`` (e.g. the actors of one frame) added."""
        if len(boxes) == 0:
            return self
        t = cast(self.view, boxes, step, ground=False, initial_t=self.t, rays=self.rays).t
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


def _normals(axis: np.ndarray, sign: np.ndarray) -> np.ndarray:
    n = np.zeros(axis.shape + (3,))
    n[np.arange(axis.size), axis] = sign
    return n


def sky_radiance(dirs: np.ndarray, light: Lighting, seed: int) -> np.ndarray:
    """Linear radiance (N, 3) of the sky seen along unit directions (N, 3)."""
    up = np.clip(dirs[:, 2], 0.0, 1.0)
    g = np.sqrt(up)[:, None]
    display = light.sky_horizon * (1 - g) + light.sky_zenith * g
    cosang = np.clip(np.einsum("ij,j->i", dirs, light.sun), 0.0, 1.0)
    display = display + 0.18 * (light.sun_rgb / light.sun_rgb.max()) * (cosang ** 24)[:, None]
    with np.errstate(divide="ignore", invalid="ignore"):
        cx = dirs[:, 0] / np.maximum(dirs[:, 2], 0.02)
        cy = dirs[:, 1] / np.maximum(dirs[:, 2], 0.02)
    clouds = fbm(cx * 1.5, cy * 1.5, seed, 3)
    density = np.clip((clouds - (1.0 - light.cloud_cover)) * 2.5, 0.0, 1.0) * np.clip(up * 8.0, 0.0, 1.0)
    cloud_colour = np.clip(light.sky_horizon * 1.1, 0, 1)
    display = display * (1 - density[:, None]) + cloud_colour * density[:, None]
    return np.clip(display, 0, 1) ** 2.2 / light.exposure


@dataclass(frozen=True, slots=True, kw_only=True)
class Renderer:
    """What stays the same for every frame of a sequence, shared by its cameras: the world, its shadow
    map, lookup tables, the vignette, and each camera's ray directions (the cameras only translate).
    """

    world: World
    calib: Calib
    width: int
    height: int
    shadows: ShadowMap
    ground_material: np.ndarray
    ground_colour: np.ndarray
    vignette: np.ndarray
    camera_rays: dict[int, Rays]

    @staticmethod
    def for_world(world: World, calib: Calib, width: int, height: int,
                  cameras: tuple[int, ...] = CAMERA_IDS) -> Renderer:
        """Precompute a sequence once for ``cameras`` (KITTI ids: 2 left, 3 right)."""
        terrain = world.ground.colours[RAW_ID["terrain"]]
        vv, uu = np.mgrid[0:height, 0:width]
        r2 = ((uu - width / 2) / (width / 2)) ** 2 + ((vv - height / 2) / (width / 2)) ** 2
        return Renderer(
            world=world, calib=calib, width=width, height=height, shadows=ShadowMap.static(world),
            ground_material=np.array([_GROUND_MATERIAL.get(r, Material.GRASS) for r in range(256)], dtype=np.uint8),
            camera_rays={c: rays_for(camera_view(calib, world.world_from_velo(0), width, height, camera=c))
                         for c in cameras},
            ground_colour=np.stack([world.ground.colours.get(r, terrain) for r in range(256)]),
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
    return Renderer.for_world(world, calib, width, height, cameras=(camera,)).render(frame, rng, camera=camera)


@dataclass(frozen=True, slots=True)
class _FrameScene:
    """What every camera of one frame sees: all boxes, the actors, and the shadow map with the actors."""

    boxes: BoxSet
    dynamic: BoxSet
    shadows: ShadowMap


def _frame_scene(r: Renderer, frame: int) -> _FrameScene:
    dynamic = r.world.dynamic_at(frame)
    return _FrameScene(boxes=BoxSet.concat([r.world.static, dynamic]), dynamic=dynamic,
                       shadows=r.shadows.with_boxes(dynamic, r.world.step))


def _radiance(r: Renderer, scene: _FrameScene, frame: int, camera: int) -> tuple[np.ndarray, np.ndarray]:
    """Linear radiance (H, W, 3) float32 and ray length (H, W) float64 (inf = sky) of one camera."""
    world, width, height = r.world, r.width, r.height
    view = camera_view(r.calib, world.world_from_velo(frame), width, height, camera=camera)
    boxes = scene.boxes
    centre = np.asarray(view.centre, dtype=np.float64)
    base = r.camera_rays[camera]  # the camera only translates between frames: same directions
    rays = Rays(origins=np.broadcast_to(centre, base.dirs.shape), dirs=base.dirs, inv=base.inv, org=list(centre),
                origin_point=centre)
    hit = cast(view, boxes, world.step, rays=rays)
    light = world.lighting
    radiance = np.empty((height, width, 3), dtype=np.float32)
    solid = np.isfinite(hit.t)
    p = centre + hit.t[solid][:, None] * base.dirs[solid]
    axis, sign = hit_faces(hit, boxes, world.step, points=p, mask=solid)
    a = axis.astype(np.int64)
    n = _normals(a, sign.astype(np.float64))
    idx = hit.index[solid]
    on_ground = idx == GROUND
    on_box = ~on_ground

    alb = np.zeros((p.shape[0], 3))
    bi = idx[on_box]
    alb[on_box] = albedo(boxes.material[bi], boxes.colour[bi], p[on_box], a[on_box], boxes.seed[bi], boxes.params[bi])
    gp = p[on_ground]
    graw = world.ground.raw_at(gp[:, 0], gp[:, 1], world.step)
    gmat = r.ground_material[np.minimum(graw, 255)]
    gcol = r.ground_colour[np.minimum(graw, 255)]
    galb = albedo(gmat, gcol, gp, np.full(gp.shape[0], 2), np.full(gp.shape[0], world.ground.seed, dtype=np.uint32),
                  np.zeros((gp.shape[0], 4), dtype=np.float32))
    paved = np.flatnonzero((graw == RAW_ID["road"]) | (graw == RAW_ID["parking"]))
    painted = paved[world.ground.paint_at(gp[paved, 0], gp[paved, 1])]
    galb[painted] = _PAINT_ALBEDO * (0.85 + 0.15 * fbm(gp[painted, 0] * 3, gp[painted, 1] * 3, 7, 1))[:, None]
    alb[on_ground] = galb

    lit = scene.shadows.lit(p, n)
    ndotl = np.clip(np.einsum("ij,j->i", n, light.sun), 0.0, 1.0) * lit
    sky_vis = 0.55 + 0.45 * n[:, 2]
    rad = alb * (light.sun_rgb * ndotl[:, None] + light.ambient_rgb * sky_vis[:, None])
    dist = hit.t[solid]
    haze = np.exp(-dist / _HAZE_M)[:, None]
    horizon = light.sky_horizon ** 2.2 / light.exposure
    radiance[solid] = rad * haze + horizon * (1 - haze)
    sky = ~solid
    radiance[sky] = sky_radiance(hit.dirs[sky], light, world.ground.seed)
    return radiance, hit.t


def _sensor(r: Renderer, radiance: np.ndarray, frame: int, rng: np.random.Generator) -> np.ndarray:
    """The camera: exposure, vignetting, gamma 2.2, Gaussian noise drawn from ``rng``, 8 bits -> (H, W, 3) uint8."""
    light = r.world.lighting
    exposure = light.exposure_at(frame)
    linear = np.clip(radiance * np.float32(exposure) * r.vignette, 0.0, 1.0)
    display = _GAMMA[(linear * (_GAMMA.size - 1)).astype(np.int64)]
    display += rng.standard_normal(display.shape, dtype=np.float32) * np.float32(light.noise_sigma)
    return np.clip(np.rint(display * 255.0), 0, 255).astype(np.uint8)
