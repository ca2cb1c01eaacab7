"""``data`` section: where the SemanticKITTI tree is, what a sample holds, the synthetic world."""

from __future__ import annotations

from pipeline.params.base import StrictModel


class SyntheticSplitSizes(StrictModel):
    train: int
    calib: int
    val: int


class SyntheticParams(StrictModel):
    seed: int
    sequences: SyntheticSplitSizes
    frames_per_sequence: int
    label_every: int
    image_width: int
    image_height: int
    grid: tuple[int, int, int]
    workers: int


class SplitSequences(StrictModel):
    train: list[str]
    calib: list[str]
    val: list[str]


class DataParams(StrictModel):
    root: str | None
    synthetic_dir: str
    window: int
    image_size: tuple[int, int]
    grid_downsample: int
    splits: SplitSequences
    synthetic: SyntheticParams
