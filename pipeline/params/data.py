"""``data`` section: where the SemanticKITTI tree is, what a sample holds, the synthetic world."""

from __future__ import annotations

from typing import Any

from pydantic import Field, field_validator

from pipeline.params.base import StrictModel
from reliocc.data.synthetic.config import SyntheticConfig


class SplitSequences(StrictModel):
    """Sequence ids per split; one id alone (``--set data.splits.val=08``) is a list of one."""

    train: list[str]
    calib: list[str]
    val: list[str]

    @field_validator("train", "calib", "val", mode="before")
    @classmethod
    def _one_id_is_a_list(cls, value: Any) -> Any:
        return [value] if isinstance(value, str) else value


class DataParams(StrictModel):
    root: str | None
    synthetic_dir: str
    window: int = Field(ge=0)
    image_size: tuple[int, int]
    grid_downsample: int = Field(ge=1)
    splits: SplitSequences
    workers: int = Field(ge=1)
    synthetic: SyntheticConfig

    def sample_args(self) -> dict[str, Any]:
        """What every sample of a split needs (``reliocc.data.dataset.open_split``'s keyword arguments):
        ``window``, ``image_size`` and ``grid_downsample``; every command opens its splits with them."""
        return {"window": self.window, "image_size": tuple(self.image_size), "grid_downsample": self.grid_downsample}
