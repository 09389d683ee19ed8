"""JSON for the run's records (summary.json, checkpoint metadata, the sweep's tables): numpy scalars
and arrays written as plain numbers and lists, and files replaced whole (never a half-written one)."""

import json
import os

import numpy as np


def json_default(o):
    """``json.dump(..., default=json_default)``: numpy integers, floats and arrays as JSON numbers and
    lists; anything else as its ``str``."""
    if isinstance(o, np.integer):
        return int(o)
    if isinstance(o, np.floating):
        return float(o)
    if isinstance(o, np.ndarray):
        return o.tolist()
    return str(o)


def write_json_atomic(path, data):
    """Write ``data`` to ``path`` through a temporary file renamed into place."""
    tmp = path + ".part"
    with open(tmp, "w") as f:
        json.dump(data, f, indent=2, default=json_default)
        f.write("\n")
    os.replace(tmp, path)
