"""Write the synthetic world as a SemanticKITTI tree with a manifest, in parallel, reproducibly.

The work is cut into jobs that each depend only on the config: per sequence one ground-truth job
(calib, poses, voxels) and render jobs of ``RENDER_CHUNK`` frames (a sequence of at most that many
frames is one job) (images and depth of both
cameras: ``image_2/``, ``depth_2/`` for camera 2, ``image_3/``, ``depth_3/`` for camera 3). Every job
rebuilds its sequence's world from the sequence seed, so the files are the same whatever the
number of worker processes or the order the jobs finish in. The tree is written into a temporary
folder that replaces ``out`` only when complete.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np

from reliocc.atomic import atomic_dir
from reliocc.classes import IGNORE, remap_lut
from reliocc.data.manifest import MANIFEST_VERSION, content_hash, grid_to_json, histogram_to_json, tree_files, write_manifest
from reliocc.data.semantickitti import (
    CAMERAS, depth_path, frame_name, image_path, sequence_dir, write_calib, write_depth, write_image, write_poses, write_voxels,
)
from reliocc.data.synthetic import transforms as tf
from reliocc.data.synthetic.config import GENERATOR_VERSION, SENSOR_STREAMS, SPLITS, STREAM_WORLD, SyntheticConfig, sequence_rng
from reliocc.data.synthetic.labels import label_frames
from reliocc.data.synthetic.lidar import LidarSpec
from reliocc.data.synthetic.render import Renderer
from reliocc.data.synthetic.rig import CAMERA_IDS, kitti_calib
from reliocc.data.synthetic.street import build_world
from reliocc.data.synthetic.world import World

__all__ = ["generate_dataset", "build_sequence_world", "RENDER_CHUNK"]

RENDER_CHUNK = 15
"""Frames per render job."""
_RAW_TO_TRAIN = remap_lut()
_FOLDER = dict(zip(CAMERA_IDS, CAMERAS))
"""Camera id -> image folder: 2 -> image_2, 3 -> image_3."""


def build_sequence_world(config: SyntheticConfig, split: str, index: int) -> World:
    """The world of sequence ``index`` of ``split`` (deterministic in the config)."""
    return build_world(sequence_rng(config.seed, split, index, STREAM_WORLD), frames=config.frames_of(split),
                       sweep_step_m=config.sweep_step_m)


def _truth_job(config: SyntheticConfig, name: str, split: str, index: int, out: str,
               world: World | None = None) -> dict[str, Any]:
    world = build_sequence_world(config, split, index) if world is None else world
    folder = sequence_dir(out, name)
    calib = kitti_calib(config.image_width, config.image_height)
    write_calib(folder / "calib.txt", calib)
    cam0_to_world = tf.matmul(world.poses, tf.inverse(calib.Tr))   # (F, 4, 4), without BLAS
    write_poses(folder / "poses.txt", tf.matmul(tf.inverse(cam0_to_world[0]), cam0_to_world))
    counts = np.zeros(256, dtype=np.int64)
    lidar = LidarSpec.for_voxel(config.stored_grid.voxel_size)
    for fl in label_frames(world, config.stored_grid, config.labelled_frames(split), lidar, fine_step=config.world_voxel):
        write_voxels(folder / "voxels" / frame_name(fl.frame), fl.raw, fl.invalid, fl.occupancy)
        train = _RAW_TO_TRAIN[fl.raw]
        train[fl.invalid] = IGNORE
        counts += np.bincount(train.reshape(-1), minlength=256)
    return {"kind": "truth", "name": name, "split": split, "counts": counts}


def _render_job(config: SyntheticConfig, name: str, split: str, index: int, frames: tuple[int, int],
                out: str, world: World | None = None) -> dict[str, Any]:
    world = build_sequence_world(config, split, index) if world is None else world
    calib = kitti_calib(config.image_width, config.image_height)
    renderer = Renderer.for_world(world, calib, config.image_width, config.image_height, cameras=CAMERA_IDS,
                                  frames=frames)
    for t in range(*frames):
        rngs = {c: sequence_rng(config.seed, split, index, SENSOR_STREAMS[c], t) for c in CAMERA_IDS}
        for camera, (image, depth) in renderer.render_cameras(t, rngs).items():
            write_image(image_path(out, name, t, _FOLDER[camera]), image)
            write_depth(depth_path(out, name, t, _FOLDER[camera]), depth)
    return {"kind": "render", "name": name, "split": split, "frames": frames[1] - frames[0]}


def _sequence_job(config: SyntheticConfig, name: str, split: str, index: int, out: str) -> dict[str, Any]:
    """A short sequence (at most ``RENDER_CHUNK`` frames) in one job: its world is built once."""
    world = build_sequence_world(config, split, index)
    _render_job(config, name, split, index, (0, config.frames_of(split)), out, world)
    return _truth_job(config, name, split, index, out, world)


def _jobs(config: SyntheticConfig, out: str) -> list[tuple[Callable[..., dict[str, Any]], tuple]]:
    truth, render = [], []
    for name, split, index in config.sequence_plan():
        if config.frames_of(split) <= RENDER_CHUNK:
            truth.append((_sequence_job, (config, name, split, index, out)))
            continue
        truth.append((_truth_job, (config, name, split, index, out)))
        for a in range(0, config.frames_of(split), RENDER_CHUNK):
            b = min(a + RENDER_CHUNK, config.frames_of(split))
            render.append((_render_job, (config, name, split, index, (a, b), out)))
    return truth + render  # the longer ground-truth jobs first balances the workers


def _call(job: tuple[Callable[..., dict[str, Any]], tuple]) -> dict[str, Any]:
    fn, args = job
    return fn(*args)


@contextlib.contextmanager
def _pool(processes: int) -> Iterator[Any]:
    """A process pool; forked where the platform can (no re-import of ``__main__``), else spawned.

    Children start with one BLAS / OpenMP thread each: the pool provides the parallelism.
    """
    keys = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")
    saved = {k: os.environ.get(k) for k in keys}
    os.environ.update({k: "1" for k in keys})
    try:
        method = "fork" if "fork" in multiprocessing.get_all_start_methods() else "spawn"
        pool = multiprocessing.get_context(method).Pool(processes=processes)
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
    try:
        yield pool
    finally:
        pool.terminate()
        pool.join()


def generate_dataset(out: str | os.PathLike[str], config: SyntheticConfig, *, workers: int = 1,
                     progress: Callable[[int, int], None] | None = None) -> dict[str, Any]:
    """Generate the tree in ``out`` (replaced atomically) and return its manifest.

    ``progress(done, total)`` is called after each job; ``workers`` > 1 uses that many processes.
    """
    out = Path(out)
    with atomic_dir(out) as tmp:
        jobs = _jobs(config, str(tmp))
        results: list[dict[str, Any]] = []
        if workers <= 1:
            if progress:
                progress(0, len(jobs))
            for k, job in enumerate(jobs):
                results.append(_call(job))
                if progress:
                    progress(k + 1, len(jobs))
        else:
            with _pool(min(workers, len(jobs))) as pool:
                if progress:  # after the workers started, so no progress-bar thread is forked
                    progress(0, len(jobs))
                for k, result in enumerate(pool.imap_unordered(_call, jobs)):
                    results.append(result)
                    if progress:
                        progress(k + 1, len(jobs))
        manifest = _manifest(config, tmp, results)
        write_manifest(tmp, manifest)
    return manifest


def _manifest(config: SyntheticConfig, root: Path, results: list[dict[str, Any]]) -> dict[str, Any]:
    plan = config.sequence_plan()
    counts = {split: np.zeros(256, dtype=np.int64) for split in SPLITS}
    for r in results:
        if r["kind"] == "truth":
            counts[r["split"]] += r["counts"]
    splits = {}
    for split in SPLITS:
        names = [name for name, s, _ in plan if s == split]
        splits[split] = {
            "sequences": names,
            "frames": len(names) * config.frames_of(split),
            "labelled_frames": len(names) * len(config.labelled_frames(split)),
            "class_histogram": histogram_to_json(counts[split]),
        }
    files = tree_files(root)
    generator = config.as_dict()
    generator["version"] = GENERATOR_VERSION
    return {
        "format": "semantickitti", "kind": "synthetic", "version": MANIFEST_VERSION, "root": ".",
        "grid": grid_to_json(config.stored_grid), "image_size": [config.image_width, config.image_height],
        "generator": generator, "splits": splits, "cameras": {name: list(CAMERAS) for name, _, _ in plan},
        "content_hash": content_hash(root, files), "num_files": len(files),
    }
