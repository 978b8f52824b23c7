"""``config/params/<executable>.yaml``: every parameter of a node, its default and its meaning,
in the ``ros__parameters`` form ``--ros-args --params-file`` reads.

One line per parameter, dotted names flat (``lockstep.enabled: false   # what it does``),
under ``<node name>: ros__parameters:``. ``scripts/write_params.py`` writes the files from the
parameters the nodes really declare (it builds each node); ``tests/test_params_files.py``
checks that they still match and that a node started with one uses its values. A node's
``--help`` lists its file (:func:`help_text`), so the listing is those same declarations.
"""
from __future__ import annotations

import re
from pathlib import Path
from typing import NamedTuple

import yaml

from .paths import config_dir

_LINE = re.compile(r"^    (?P<name>[A-Za-z_][\w.]*):(?P<value>[^#]*?)\s*(#\s?(?P<doc>.*))?$")


class ParamEntry(NamedTuple):
    name: str
    default: object
    description: str


def params_file(executable: str) -> Path:
    """The params file of ``executable`` (``sim``, ``record``, ...)."""
    return config_dir() / "params" / f"{executable}.yaml"


def read_params_file(path: str | Path) -> tuple[str, list[ParamEntry]]:
    """The node name and the entries of a params file written by :func:`format_params_file`."""
    text = Path(path).read_text(encoding="utf-8")
    doc = yaml.safe_load(text)
    (node, body), = doc.items()
    values = body["ros__parameters"]
    entries = []
    for line in text.splitlines():
        match = _LINE.match(line)
        if match and match["name"] in values:
            entries.append(ParamEntry(match["name"], values[match["name"]],
                                      (match["doc"] or "").strip()))
    return node, entries


def format_params_file(node: str, entries: list[ParamEntry], header: str) -> str:
    """A params file: ``header`` as comments, then one commented line per entry."""
    lines = [f"# {line}".rstrip() for line in header.splitlines()]
    lines += [f"{node}:", "  ros__parameters:"]
    for entry in entries:
        value = yaml.safe_dump(entry.default, default_flow_style=True, width=1000)
        value = value.strip().removesuffix("...").strip()
        line = f"    {entry.name}: {value}"
        lines.append(f"{line:<52} # {entry.description}" if entry.description else line)
    return "\n".join(lines) + "\n"


def help_text(executable: str) -> str:
    """``--help``'s parameter listing for ``executable``, from its params file."""
    path = params_file(executable)
    try:
        node, entries = read_params_file(path)
    except FileNotFoundError:
        return ""
    width = max(len(e.name) for e in entries)
    shown = [_show(e.default) for e in entries]
    value_width = min(max(len(v) for v in shown), 28)
    rows = [f"  {e.name:<{width}}  {v:<{value_width}}  {e.description}".rstrip()
            for e, v in zip(entries, shown)]
    return (f"parameters of node {node} (defaults; set with -p NAME:=VALUE or --params-file "
            f"{path}):\n" + "\n".join(rows))


def _show(value: object) -> str:
    return repr(value) if isinstance(value, str) else yaml.safe_dump(
        value, default_flow_style=True).strip().removesuffix("...").strip()
