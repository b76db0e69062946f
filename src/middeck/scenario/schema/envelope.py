"""The operating envelope table (middeck verify) and the design table (middeck design)."""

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


class DesignTable(BaseModel):
    """The design problem that ``middeck design`` solves: scenario keys as design variables, the
    objective and a few settings (:mod:`middeck.synthesis.spec`). Its variables are checked
    against the scenario at their bounds by ``middeck check`` and ``middeck design``."""

    model_config = ConfigDict(extra="allow", frozen=True, allow_inf_nan=False)
