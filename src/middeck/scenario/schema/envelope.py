"""The operating envelope table (middeck verify)."""

from __future__ import annotations

from pydantic import (
    BaseModel,
    ConfigDict,
)


class EnvelopeTable(BaseModel):
    """The operating envelope that ``middeck verify`` searches: dotted scenario keys as
    dimensions and a few settings (:mod:`middeck.verification.envelope`). Its dimensions are checked
    against the scenario by ``middeck check`` and ``middeck verify``."""

    model_config = ConfigDict(extra="allow", frozen=True, allow_inf_nan=False)
