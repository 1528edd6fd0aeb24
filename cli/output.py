"""The commands' way to write files: ``fkcore.output`` (whole or nothing,
never over an input, a device or a link's folder), and the inputs a
command's options name, which no output may be."""

from __future__ import annotations

from fkcore.output import all_or_nothing, open_output, output_path, plan, refuse_binary_terminal  # noqa: F401

# options whose values are files the command reads
_INPUT_OPTIONS = ("hierarchy", "inputs", "angles", "from_list", "manifest")


def inputs_of(args) -> list[str]:
    """The files ``args`` names as inputs (hierarchies, angle sets, lists)."""
    names = []
    for option in _INPUT_OPTIONS:
        value = getattr(args, option, None)
        for item in value if isinstance(value, list) else [value]:
            if isinstance(item, str) and item != "-":
                names.append(item)
    return names


def output_suffix(output: str, to: str | None, formats, command: str) -> str:
    """The extension that picks the format: OUT's, or --to's (needed for -)."""
    from pathlib import Path

    from fkcore.errors import InputError

    wanted = None if to is None else "." + to.lstrip(".").lower()
    choices = ", ".join(f.lstrip(".") for f in formats)
    if wanted is not None and wanted not in formats:
        raise InputError(f"cannot write {to!r} ({command} writes: {choices})", "--to")
    if output == "-":
        if wanted is None:
            raise InputError(f"give the format with --to to write to stdout ({choices})", "-o")
        return wanted
    suffix = Path(output).suffix.lower()
    if suffix not in formats:
        if not suffix and Path(output).is_dir():         # as fk pose says it
            raise InputError("is a folder; give a file name for the output", output)
        raise InputError(f"cannot write {repr(suffix) if suffix else 'a file without an extension'} "
                         f"({command} writes: {choices})", output)
    if wanted is not None and wanted != suffix:
        raise InputError(f"--to {to} does not match the extension {suffix}", output)
    return suffix
