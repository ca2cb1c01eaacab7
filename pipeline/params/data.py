"""``data`` section: where the SemanticKITTI tree is, what a sample holds, the synthetic world."""

from __future__ import annotations

from pydantic import Field

from pipeline.params.base import StrictModel


class SyntheticSplitSizes(StrictModel):
    train: int = Field(ge=0)
    calib: int = Field(ge=0)
    val: int = Field(ge=1)


class SyntheticParams(StrictModel):
    seed: int = Field(ge=0)
    sequences: SyntheticSplitSizes
    frames_per_sequence: int = Field(ge=1)
    label_every: int = Field(ge=1)
    image_width: int = Field(ge=16)
    image_height: int = Field(ge=8)
    grid: tuple[int, int, int]
    workers: int = Field(ge=1)


class SplitSequences(StrictModel):
    train: list[str]
    calib: list[str]
    val: list[str]


class DataParams(StrictModel):
    root: str | None
    synthetic_dir: str
    window: int = Field(ge=0)
    image_size: tuple[int, int]
    grid_downsample: int = Field(ge=1)
    splits: SplitSequences
    synthetic: SyntheticParams
