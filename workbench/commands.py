"""CLI commands that plugins add (``workbench dataset ...``, ``workbench train ...``)."""

from __future__ import annotations

import argparse
from typing import ClassVar


class Command:
    """A top-level ``workbench NAME`` command contributed by a plugin.

    ``add_arguments`` fills the command's parser (it may add sub-commands); ``run`` returns the
    exit code. Raise :class:`workbench.InputError` or :class:`workbench.SpecError` for bad input:
    the CLI prints their one-sentence message and exits 2.
    """

    name: ClassVar[str]
    help: ClassVar[str] = ""

    def add_arguments(self, parser: argparse.ArgumentParser) -> None:
        """Declare this command's arguments."""

    def run(self, args: argparse.Namespace) -> int:
        raise NotImplementedError(f"command {self.name!r} must implement run()")
