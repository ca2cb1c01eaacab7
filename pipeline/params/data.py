"""``data`` section: where the SemanticKITTI tree is, what a sample holds, the synthetic world."""

from __future__ import annotations

from pydantic import Field

from pipeline.params.base import StrictModel
from reliocc.data.synthetic.config import SyntheticConfig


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
    workers: int = Field(ge=1)
    synthetic: SyntheticConfig
