"""Node types: what a plugin registers.

A node type is a class that declares, where it is defined, its typed ports, its params and its kind::

    class MotionEnergy(Node):
        name = "features.motion_energy"
        kind = Kind.STREAM
        inputs = {"image": Input(Frame)}
        outputs = {"energy": Output(Mask)}

        class Params(BaseModel):
            threshold: int = 15

        def process(self, frame, image):
            return {"energy": Mask(...)}

Kinds and what the executor calls:

- ``SOURCE``: :meth:`Node.frames` yields ``(time_ns, {port: message})`` once per frame.
- ``PER_FRAME``: :meth:`Node.process` with one message per input; frames may be processed in any
  order, so the node keeps no state between calls.
- ``STREAM``: like per-frame, but called once per frame in frame order; the node may keep state.
- ``WINDOWED``: :meth:`Node.process` receives, per input, the list of messages of the frames in
  :meth:`Node.window` around the output frame (clipped at the ends of the stream).
- ``SINK``: like ``STREAM`` but with no outputs.

Every node emits exactly one message per output port per frame; "nothing found" is said by the
message's content, not by its absence, so frames always line up.
"""

from __future__ import annotations

import enum
import logging
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field
from typing import Any, ClassVar, Literal

from pydantic import BaseModel, ConfigDict

from workbench.messages import Message


class Kind(str, enum.Enum):
    SOURCE = "source"
    PER_FRAME = "per_frame"
    STREAM = "stream"
    WINDOWED = "windowed"
    SINK = "sink"


@dataclass(frozen=True)
class Input:
    """An input port: messages of ``type`` (or a subtype) from one upstream output."""

    type: type[Message]
    required: bool = True
    doc: str = ""


@dataclass(frozen=True)
class Output:
    """An output port: one message of ``type`` per frame."""

    type: type[Message]
    doc: str = ""


@dataclass(frozen=True)
class Window:
    """Frames a windowed node sees: ``size`` frames centred on, or trailing, the output frame."""

    size: int
    align: Literal["centre", "trailing"] = "centre"

    @property
    def before(self) -> int:
        return self.size // 2 if self.align == "centre" else self.size - 1

    @property
    def after(self) -> int:
        return self.size - 1 - self.before


class NoParams(BaseModel):
    model_config = ConfigDict(extra="forbid")


@dataclass
class Context:
    """What a node knows of the run it is part of."""

    node_id: str
    inputs: Mapping[str, str] = field(default_factory=dict)
    warn: Callable[[str], None] = field(default=lambda text: logging.getLogger("workbench").warning(text))


class Node:
    """Base class of every node type; see the module docstring."""

    name: ClassVar[str]
    kind: ClassVar[Kind] = Kind.PER_FRAME
    inputs: ClassVar[Mapping[str, Input]] = {}
    outputs: ClassVar[Mapping[str, Output]] = {}
    Params: ClassVar[type[BaseModel]] = NoParams
    doc: ClassVar[str] = ""

    def __init__(self, params: BaseModel, context: Context) -> None:
        self.params = params
        self.context = context

    # Sources
    def frames(self) -> Iterator[tuple[int, dict[str, Message]]]:
        """Yield ``(time_ns, {port: message})`` per frame (sources only)."""
        raise NotImplementedError(f"{self.name} is a source and must implement frames()")

    def length(self) -> int | None:
        """How many frames a source will yield, when known (for progress bars)."""
        return None

    # Everything else
    def window(self) -> Window:
        """The window a ``WINDOWED`` node needs (may depend on its params)."""
        raise NotImplementedError(f"{self.name} is windowed and must implement window()")

    def process(self, frame: int, **inputs: Any) -> dict[str, Message]:
        """Compute this node's outputs for ``frame`` from its inputs."""
        raise NotImplementedError(f"{self.name} must implement process()")

    def close(self) -> None:
        """Release resources; called once when the run ends, however it ends."""
