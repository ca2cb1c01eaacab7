"""Pictures of a dataset at a glance: camera frames beside top views of their voxel labels, and a frame at
the resolution the models see (the corruption preview's last column)."""

from __future__ import annotations

import cv2
import numpy as np

from reliocc.classes import CLASS_COLORS, CLASS_NAMES, EMPTY, IGNORE, IGNORE_COLOR

__all__ = ["top_view", "preview_figure", "model_input_view"]


def top_view(labels: np.ndarray) -> np.ndarray:
    """(X, Y, Z) training labels -> (X, Y, 3) uint8 bird's-eye image, forward (x) up, left (y) left.

    Each column shows its highest occupied valid voxel; columns with nothing valid are grey,
    empty columns black.
    """
    labels = np.asarray(labels)
    occupied = (labels != EMPTY) & (labels != IGNORE)
    z_top = labels.shape[2] - 1 - np.argmax(occupied[:, :, ::-1], axis=2)
    top = np.take_along_axis(labels, z_top[..., None], axis=2)[..., 0]
    any_occ = occupied.any(axis=2)
    all_ignored = (labels == IGNORE).all(axis=2)
    image = np.zeros(labels.shape[:2] + (3,), dtype=np.uint8)
    image[any_occ] = CLASS_COLORS[top[any_occ]]
    image[~any_occ & all_ignored] = IGNORE_COLOR
    # rows: x from far (top) to near; columns: y from left to right
    return np.flip(image, axis=(0, 1)).copy()


def preview_figure(frames: list[tuple[str, np.ndarray, np.ndarray]], path: str, *, dpi: int = 100) -> None:
    """Write a PNG with one row per frame: (title, image (H, W, 3) uint8, labels (X, Y, Z)) -> image | top view.

    A legend lists the classes that occur.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch

    rows = len(frames)
    fig, axes = plt.subplots(rows, 2, figsize=(12, 2.6 * rows), gridspec_kw={"width_ratios": [3.3, 1]}, squeeze=False)
    present: set[int] = set()
    for r, (title, image, labels) in enumerate(frames):
        axes[r, 0].imshow(image)
        axes[r, 0].set_title(title, fontsize=9)
        axes[r, 1].imshow(top_view(labels), interpolation="nearest")
        axes[r, 1].set_title("labels, top view (forward up)", fontsize=8)
        present |= {int(v) for v in np.unique(labels) if v not in (EMPTY, IGNORE)}
        for ax in axes[r]:
            ax.set_xticks([])
            ax.set_yticks([])
    handles = [Patch(color=CLASS_COLORS[c] / 255.0, label=CLASS_NAMES[c]) for c in sorted(present)]
    handles.append(Patch(color=IGNORE_COLOR / 255.0, label="invalid"))
    fig.legend(handles=handles, loc="lower center", ncol=min(8, len(handles)), fontsize=8, frameon=False)
    fig.tight_layout(rect=(0, 0.06, 1, 1))
    fig.savefig(path, dpi=dpi, format="png")
    plt.close(fig)


def model_input_view(image: np.ndarray, image_size: tuple[int, int], zoom: int) -> np.ndarray:
    """(H, W, 3) uint8 -> what a model sees of it: resized to ``image_size`` (W, H) with ``cv2.INTER_AREA`` as
    ``OccupancyDataset`` does (unchanged when already that size), then enlarged ``zoom`` times by nearest
    neighbour so its pixels show: (H_m * zoom, W_m * zoom, 3) uint8."""
    width, height = image_size
    if (image.shape[1], image.shape[0]) != (width, height):
        image = cv2.resize(image, (width, height), interpolation=cv2.INTER_AREA)
    return np.repeat(np.repeat(image, zoom, axis=0), zoom, axis=1)
