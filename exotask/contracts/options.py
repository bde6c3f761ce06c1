"""Shared option models for plugins (kept free of heavy imports: data tools load it without torch)."""

from pydantic import BaseModel, ConfigDict


class NoOptions(BaseModel):
    """Options of a plugin that has none."""

    model_config = ConfigDict(extra="forbid")
