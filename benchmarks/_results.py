"""Benchmark results: each script writes its figures to ``benchmarks/results/<name>.json`` and
``<name>.md``, stamped with the date, the commit and the machine, so docs can quote the current ones
with their provenance."""

import json
import os

from taichi_mps.output.provenance import stamp

RESULTS = os.path.join(os.path.dirname(os.path.abspath(__file__)), "results")


def _atomic(path, text):
    tmp = path + ".part"
    with open(tmp, "w", encoding="utf-8") as f:
        f.write(text)
    os.replace(tmp, path)


def write(name, command, data, table, folder=None):
    """``data``: anything json can hold (the rows); ``table``: the markdown table of the same rows.
    Returns the two paths."""
    folder = folder or RESULTS
    os.makedirs(folder, exist_ok=True)
    st = stamp()
    head = f"`{command}` — {st['date']}, commit {st['commit']}, {st['machine']}"
    base = os.path.join(folder, name)
    _atomic(base + ".json", json.dumps({"command": command, **st, "results": data}, indent=1, default=float) + "\n")
    _atomic(base + ".md", f"{head}\n\n{table.strip()}\n")
    return base + ".json", base + ".md"


def save(name, script, argv, data, table):
    """:func:`write` for a script's run: the command from the script's path and its arguments (``argv``,
    or the process's), each written path printed."""
    import sys

    args = argv if argv is not None else sys.argv[1:]
    command = f"python benchmarks/{script} " + " ".join(args)
    for path in write(name, command.strip(), data, table):
        print(f"wrote {path}")


def parse_row(text):
    """A ``--row`` of option sets: ``label:name=value,...`` (``--set`` style; a bare label: the defaults)
    as (label, {name: value})."""
    label, _, rest = text.partition(":")
    return label, dict(kv.split("=", 1) for kv in rest.split(",") if kv)
