"""Command groups: subcommands imported on first use, and a group whose first argument may be the default ``apply``.

Kept apart from ``pipeline.cli`` (which names every command module) so that a command module using a
group does not import the module that imports it.
"""

from __future__ import annotations

import importlib
from typing import Any

import typer
from typer.core import TyperGroup


class LazyCommands(TyperGroup):
    """A group whose subcommands are the ``app`` of modules imported on first use (``commands_by_module``)."""

    modules: dict[str, str] = {}

    def list_commands(self, ctx: Any) -> list[str]:
        return list(self.modules)

    def get_command(self, ctx: Any, name: str) -> Any:
        if name not in self.modules:
            return None
        command = typer.main.get_command(importlib.import_module(self.modules[name]).app)
        command.name = name
        return command


class DefaultApplyGroup(TyperGroup):
    """A group whose first argument, when it is no subcommand, starts the default ``apply`` command
    (``reliocc corrupt INPUT OUTPUT`` = ``reliocc corrupt apply INPUT OUTPUT``)."""

    default_command = "apply"

    def parse_args(self, ctx: Any, args: list[str]) -> list[str]:
        if args and args[0] not in self.commands and args[0] not in ctx.help_option_names:
            args = [self.default_command, *args]
        return super().parse_args(ctx, args)
