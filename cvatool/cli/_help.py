"""Help text in click's conventions: no ``<bool>``-style type placeholders.

typer's rich help prints a type beside every parameter, flags included
(``--json <bool>``, which reads as if the flag took a value), and shows a
required variadic argument as ``{LOG...}...``.  :class:`CvatoolGroup` (the
app's group class) gives every parameter of every command, once, the
metavar that click, sqlite-utils and most command lines use: none for a flag,
``[a|b]`` for a choice, ``INTEGER``, ``FLOAT``, ``TEXT`` or ``PATH`` for a
value, and ``LOG...`` / ``[LOG]...`` for a variadic argument.  Parsing is
untouched: only the help's labels change.
"""

from __future__ import annotations

import typing
from pathlib import Path
from typing import Any

from typer.core import TyperArgument, TyperGroup, TyperOption

_SCALARS = {int: "INTEGER", float: "FLOAT", str: "TEXT", Path: "PATH"}


def _label(annotation: Any) -> str | None:
    """The click-style label of a parameter's type annotation, or None if unknown."""
    origin = typing.get_origin(annotation)
    args = [a for a in typing.get_args(annotation) if a is not type(None)]
    if origin is typing.Literal:
        return "[" + "|".join(str(a) for a in args) + "]"
    if origin is not None and len(args) == 1:  # list[X], X | None
        return _label(args[0])
    if isinstance(annotation, type):
        for typ, label in _SCALARS.items():
            if issubclass(annotation, typ):
                return label
    return None


def _usage(param: TyperArgument) -> list[str]:
    name = str(param.metavar or (param.name or "ARG").upper()).removesuffix("...")
    if param.nargs != 1:
        return [f"{name}..." if param.required else f"[{name}]..."]
    return [name if param.required else f"[{name}]"]


def _tidy(param: Any) -> None:
    """Give one parameter its click-style label (idempotent)."""
    if isinstance(param, TyperArgument):
        pieces = _usage(param)
        # Instance attributes shadow the methods: the panel shows the name alone.
        param.display_type_rich = lambda ctx: None  # type: ignore[method-assign]
        param.get_usage_pieces = lambda ctx: pieces  # type: ignore[method-assign]
        return
    if not isinstance(param, TyperOption) or param.metavar is not None:
        return
    if param.is_flag or param.count:
        param.metavar = ""
        return
    desc = getattr(param, "type_descriptor", None)
    label = _label(getattr(desc, "annotation", None))
    if label is not None:
        param.metavar = label


def _tidy_command(command: Any) -> None:
    if getattr(command, "_cvatool_tidy", False):
        return
    command._cvatool_tidy = True
    for param in command.params:
        _tidy(param)
    params_of = command.get_params

    def get_params(ctx: Any) -> list[Any]:  # the --help option is made per context
        params = params_of(ctx)
        for param in params:
            _tidy(param)
        return list(params)

    command.get_params = get_params
    for sub in getattr(command, "commands", {}).values():
        _tidy_command(sub)


class CvatoolGroup(TyperGroup):
    """typer's group, with every parameter's help label in click's conventions."""

    def get_params(self, ctx: Any) -> list[Any]:
        """The group's parameters (help, version, completion...), tidied."""
        params = super().get_params(ctx)
        for param in params:
            _tidy(param)
        return params

    def get_command(self, ctx: Any, cmd_name: str) -> Any:
        """A command (or sub-group), its parameters tidied."""
        command = super().get_command(ctx, cmd_name)
        if command is not None:
            _tidy_command(command)
        return command
