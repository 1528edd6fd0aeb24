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
