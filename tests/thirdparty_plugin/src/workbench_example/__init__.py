"""Example third-party plugin: trivial numeric nodes (the engine's tests and benchmarks use them)."""

from __future__ import annotations

import time
from collections.abc import Iterator
from typing import ClassVar

from pydantic import BaseModel, ConfigDict, Field, field_validator

from workbench import Input, Kind, Message, Node, Output, Window, hookimpl


class Number(Message):
    type_name: ClassVar[str] = "example.Number"
    value: float


class Count(Number):
    """A subtype of Number: accepted wherever a Number is."""

    type_name: ClassVar[str] = "example.Count"


class Text(Message):
    type_name: ClassVar[str] = "example.Text"
    text: str


class CounterParams(BaseModel):
    model_config = ConfigDict(extra="forbid")
    frames: int = Field(10, ge=0)
    fps: float = Field(25.0, gt=0)


class Counter(Node):
    """Counts 0, 1, 2, ... one per frame."""

    name: ClassVar[str] = "example.counter"
    kind: ClassVar[Kind] = Kind.SOURCE
    outputs = {"count": Output(Count)}
    Params = CounterParams

    def length(self) -> int | None:
        return self.params.frames

    def frames(self) -> Iterator[tuple[int, dict[str, Message]]]:
        step = int(1e9 / self.params.fps)
        for i in range(self.params.frames):
            yield i * step, {"count": Count(value=float(i))}


class ScaleParams(BaseModel):
    model_config = ConfigDict(extra="forbid")
    factor: float = 2.0


class Scale(Node):
    """value × factor."""

    name: ClassVar[str] = "example.scale"
    inputs = {"x": Input(Number)}
    outputs = {"y": Output(Number)}
    Params = ScaleParams

    def process(self, frame: int, x: Number) -> dict[str, Message]:
        return {"y": Number(value=x.value * self.params.factor)}


class Add(Node):
    """a + b, b optional."""

    name: ClassVar[str] = "example.add"
    inputs = {"a": Input(Number), "b": Input(Number, required=False)}
    outputs = {"sum": Output(Number)}

    def process(self, frame: int, a: Number, b: Number | None) -> dict[str, Message]:
        return {"sum": Number(value=a.value + (b.value if b is not None else 0.0))}


class WindowParams(BaseModel):
    model_config = ConfigDict(extra="forbid")
    window: int = 3
    align: str = "centre"

    @field_validator("window")
    @classmethod
    def _odd(cls, value: int) -> int:
        if value < 1 or value % 2 == 0:
            raise ValueError("must be an odd integer >= 1")
        return value


class WindowSum(Node):
    """Sum of the values in a window around (or trailing) the frame."""

    name: ClassVar[str] = "example.window_sum"
    kind: ClassVar[Kind] = Kind.WINDOWED
    inputs = {"x": Input(Number)}
    outputs = {"sum": Output(Number)}
    Params = WindowParams

    def window(self) -> Window:
        return Window(self.params.window, "trailing" if self.params.align == "trailing" else "centre")

    def process(self, frame: int, x: list[Number]) -> dict[str, Message]:
        return {"sum": Number(value=sum(m.value for m in x))}


class RunningSum(Node):
    """Cumulative sum: state kept across frames."""

    name: ClassVar[str] = "example.running_sum"
    kind: ClassVar[Kind] = Kind.STREAM
    inputs = {"x": Input(Number)}
    outputs = {"total": Output(Number)}

    def __init__(self, params: BaseModel, context) -> None:  # type: ignore[no-untyped-def]
        super().__init__(params, context)
        self.total = 0.0

    def process(self, frame: int, x: Number) -> dict[str, Message]:
        self.total += x.value
        return {"total": Number(value=self.total)}


class FailParams(BaseModel):
    model_config = ConfigDict(extra="forbid")
    at: int = 3
    wrong_type: bool = False


class FailAt(Node):
    """Raises at frame ``at`` (or returns the wrong message type there)."""

    name: ClassVar[str] = "example.fail_at"
    inputs = {"x": Input(Number)}
    outputs = {"y": Output(Number)}
    Params = FailParams

    def process(self, frame: int, x: Number) -> dict[str, Message]:
        if frame == self.params.at:
            if self.params.wrong_type:
                return {"y": Text(text="oops")}
            raise ValueError("the example node was told to fail here")
        return {"y": x}


class SleepParams(BaseModel):
    model_config = ConfigDict(extra="forbid")
    seconds: float = Field(0.01, ge=0)


class Sleep(Node):
    """Passes its input on after sleeping: a stand-in for a slow node."""

    name: ClassVar[str] = "example.sleep"
    inputs = {"x": Input(Number)}
    outputs = {"y": Output(Number)}
    Params = SleepParams

    def process(self, frame: int, x: Number) -> dict[str, Message]:
        time.sleep(self.params.seconds)
        return {"y": x}


class CollectParams(BaseModel):
    model_config = ConfigDict(extra="forbid")
    path: str


class Collect(Node):
    """A sink: appends every value it is given to a text file."""

    name: ClassVar[str] = "example.collect"
    kind: ClassVar[Kind] = Kind.SINK
    inputs = {"x": Input(Number)}
    Params = CollectParams

    def process(self, frame: int, x: Number) -> dict[str, Message]:
        with open(self.params.path, "a") as out:
            out.write(f"{frame} {x.value:g}\n")
        return {}


class Label(Node):
    """A Text message per frame: a port type that a Number input must reject."""

    name: ClassVar[str] = "example.label"
    inputs = {"x": Input(Number)}
    outputs = {"text": Output(Text)}

    def process(self, frame: int, x: Number) -> dict[str, Message]:
        return {"text": Text(text=f"frame {frame}: {x.value:g}")}


@hookimpl
def register_node_types(register):  # type: ignore[no-untyped-def]
    for node_type in (Counter, Scale, Add, WindowSum, RunningSum, FailAt, Sleep, Collect, Label):
        register(node_type)


@hookimpl
def register_message_types(register):  # type: ignore[no-untyped-def]
    for message_type in (Number, Count, Text):
        register(message_type)
