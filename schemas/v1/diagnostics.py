"""Per-service health: what was rejected and why, which inputs are stale, counters."""

from typing import Annotated

from pydantic import Field

from giveway.schemas.v1.common import Identifier, Message, Seconds


class Rejection(Message):
    stream: Identifier
    reason: Annotated[str, Field(max_length=1000)]
    stamp: Seconds = Field(description="when it was rejected")


class Diagnostics(Message):
    stamp: Seconds
    service: Identifier
    counters: Annotated[dict[Identifier, Annotated[int, Field(ge=0)]], Field(max_length=256)] = {}
    rejections: Annotated[list[Rejection], Field(max_length=100, description="latest rejections, newest last")] = []
    stale_inputs: Annotated[list[Identifier], Field(max_length=32)] = []
    warnings: Annotated[list[Annotated[str, Field(max_length=1000)]], Field(max_length=1000)] = []
