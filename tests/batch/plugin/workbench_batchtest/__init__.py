"""Test-only plugin for the batch tests: a source that reads numbers from the clip's input file,
CPU work per frame, a running total, and a node that kills its own process once.

A file of numbers stands in for a video: one number per line; a line that is not a number makes
the file corrupt (InputError, as an undecodable video would be), and a negative number makes
``batchtest.work`` raise mid-run (a node failure).
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path
from typing import ClassVar

from pydantic import BaseModel, ConfigDict, Field

from workbench import Input, InputError, Kind, Message, Node, Output, hookimpl


class Value(Message):
    type_name: ClassVar[str] = "batchtest.Value"
    value: float


class NumbersParams(BaseModel):
    model_config = ConfigDict(extra="forbid")
    path: str
    fps: float = Field(25.0, gt=0)


class Numbers(Node):
    """One frame per line of a text file of numbers."""

    name: ClassVar[str] = "batchtest.numbers"
    kind: ClassVar[Kind] = Kind.SOURCE
    outputs = {"value": Output(Value)}
    Params = NumbersParams

    def __init__(self, params: NumbersParams, context) -> None:  # type: ignore[no-untyped-def]
        super().__init__(params, context)
        self.values: list[float] = []
        for number, line in enumerate(Path(params.path).read_text().splitlines(), start=1):
            try:
                self.values.append(float(line))
            except ValueError:
                raise InputError(f"{params.path}: line {number} is not a number") from None
        if not self.values:
            raise InputError(f"{params.path}: no numbers")

    def length(self) -> int | None:
        return len(self.values)

    def frames(self) -> Iterator[tuple[int, dict[str, Message]]]:
        step = int(1e9 / self.params.fps)
        for index, value in enumerate(self.values):
            yield index * step, {"value": Value(value=value)}


class WorkParams(BaseModel):
    model_config = ConfigDict(extra="forbid")
    iterations: int = Field(1000, ge=0)


class Work(Node):
    """Deterministic CPU work per frame (a pure-Python mixing loop); raises on a negative value."""

    name: ClassVar[str] = "batchtest.work"
    inputs = {"x": Input(Value)}
    outputs = {"y": Output(Value)}
    Params = WorkParams

    def process(self, frame: int, x: Value) -> dict[str, Message]:
        if x.value < 0:
            raise ValueError(f"negative value {x.value:g}")
        state = int(x.value * 1000) & 0xFFFFFFFF
        for _ in range(self.params.iterations):
            state = (state * 1103515245 + 12345) & 0x7FFFFFFF
        return {"y": Value(value=x.value + state / 2**31)}


class Total(Node):
    """Running sum: state across frames."""

    name: ClassVar[str] = "batchtest.total"
    kind: ClassVar[Kind] = Kind.STREAM
    inputs = {"x": Input(Value)}
    outputs = {"total": Output(Value)}

    def __init__(self, params: BaseModel, context) -> None:  # type: ignore[no-untyped-def]
        super().__init__(params, context)
        self.total = 0.0

    def process(self, frame: int, x: Value) -> dict[str, Message]:
        self.total += x.value
        return {"total": Value(value=self.total)}


class CrashParams(BaseModel):
    model_config = ConfigDict(extra="forbid")
    marker: str = Field("", description="the process exits unless this file exists; empty: never")
    at: int = 2


class CrashOnce(Node):
    """Passes values through; at frame ``at`` kills its own process unless ``marker`` exists.

    It creates the marker first, so the retry of the same job on a fresh worker succeeds.
    """

    name: ClassVar[str] = "batchtest.crash_once"
    inputs = {"x": Input(Value)}
    outputs = {"y": Output(Value)}
    Params = CrashParams

    def process(self, frame: int, x: Value) -> dict[str, Message]:
        marker = Path(self.params.marker) if self.params.marker else None
        if frame == self.params.at and marker is not None and not marker.exists():
            marker.write_text(str(os.getpid()))
            os._exit(70)
        return {"y": Value(value=x.value)}


@hookimpl
def register_node_types(register):  # type: ignore[no-untyped-def]
    for node_type in (Numbers, Work, Total, CrashOnce):
        register(node_type)


@hookimpl
def register_message_types(register):  # type: ignore[no-untyped-def]
    register(Value)
