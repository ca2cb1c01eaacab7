"""The base of the pipeline's section models: unknown keys rejected, values validated."""

from __future__ import annotations

from pydantic import BaseModel

from reliocc.schema import STRICT_KEYS


class StrictModel(BaseModel):
    """A frozen pydantic model that rejects unknown keys (a typo is an error, never ignored)."""

    model_config = STRICT_KEYS
