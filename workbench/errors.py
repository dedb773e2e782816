"""The errors the workbench reports to users: one sentence naming what went wrong and where."""

from __future__ import annotations


class WorkbenchError(Exception):
    """Base of every user-facing error; ``exit_code`` is what the CLI returns for it."""

    exit_code = 1


class SpecError(WorkbenchError):
    """A pipeline spec that cannot be loaded or type-checked (exit code 2).

    ``where`` is ``file:line`` when known, ``node`` the node id and ``field`` the offending field.
    """

    exit_code = 2

    def __init__(
        self,
        message: str,
        *,
        where: str | None = None,
        node: str | None = None,
        field: str | None = None,
    ) -> None:
        self.where, self.node, self.field, self.reason = where, node, field, message
        prefix = "".join(
            part
            for part in (
                f"{where}: " if where else "",
                f"node '{node}': " if node else "",
                f"{field} " if field else "",
            )
        )
        super().__init__(prefix + message)


class InputError(WorkbenchError):
    """An input that cannot be read: a missing, empty or corrupt file (exit code 2)."""

    exit_code = 2


class NodeFailure(WorkbenchError):
    """A node raised while processing a frame (exit code 1)."""

    exit_code = 1

    def __init__(self, node_id: str, plugin: str, frame: int | None, cause: BaseException) -> None:
        self.node_id, self.plugin, self.frame, self.cause = node_id, plugin, frame, cause
        at = f" at frame {frame}" if frame is not None else ""
        detail = str(cause) or type(cause).__name__
        super().__init__(f"node '{node_id}' ({plugin}) failed{at}: {detail}")
