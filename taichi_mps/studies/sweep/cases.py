"""The cases of a sweep (``python -m taichi_mps.sweep``): ``--grid`` and ``--set`` read and checked
against the scene, the cartesian product, each case's folder, the batches of cases that can share one
``Simulation``, and which cases ``--resume`` may skip. No Dask here (:mod:`.engine` runs them).

A case is its parameter overrides; its identity for ``--resume`` is the scene's whole resolved
parameter set (``summary.json["parameters"]``), so any changed parameter makes it a new case.
"""

import itertools
import json
import math
import os
import re

from ...core.options import BATCH_SHARED as SIMULATION_SHARED  # batched cases agree on these
from ...core.scene import CHOICES, NUMERICS, SceneError, coerce, load_scene
from ...output.jsonio import json_default

#: the slosh scene's grid when none is given: the study's 17 ratios ω/ω₁ (its Fig. 3)
DEFAULT_RATIOS = (0.7, 0.75, 0.8, 0.85, 0.9, 0.95, 0.96, 0.97, 0.98, 0.99, 1.0, 1.05, 1.1, 1.15, 1.2, 1.25, 1.3)

#: what a batch shares in this sweep: the Simulation's keys, every numerical option (the Runner and the
#: guards read probe_interval, frame_interval, pressure_average and the guard thresholds of case 0) and
#: end_time (a batch runs to its longest case's end)
BATCH_KEYS = tuple(dict.fromkeys(SIMULATION_SHARED + ("end_time",) + tuple(NUMERICS)))


class Case:
    """One case of a sweep: ``index`` (grid order), ``values`` (the swept parameters: name -> value),
    ``overrides`` (every parameter given: --set and the swept ones), ``folder`` (its output folder's
    name), and once built, ``params`` (the resolved parameters, as summary.json will hold them) and
    ``dim``."""

    def __init__(self, index, values, overrides, folder, tag=None):
        self.index, self.values, self.overrides, self.folder, self.tag = index, values, overrides, folder, tag
        self.params = None
        self.dim = None

    def __repr__(self):
        return f"Case({self.folder})"

    def label(self):
        return ", ".join(f"{k}={format_value(v)}" for k, v in self.values.items()) or self.folder


def scene_name(scene):
    """A scene's name as the sweep prints it: a bundled name, or a scene file's name without .py."""
    return os.path.splitext(os.path.basename(scene))[0]


def format_value(v):
    """A parameter value as written in a folder name or a label: floats in the fewest digits that
    read back exactly (0.7, 1e-06), everything else as str."""
    if isinstance(v, bool) or not isinstance(v, float):
        return str(v)
    for digits in range(6, 18):
        text = f"{v:.{digits}g}"
        if float(text) == v:
            return text
    return repr(v)


def _valid_names(module):
    return {**NUMERICS, **getattr(module, "PARAMETERS", {})}


def _name_and_text(flag, item, form, names, scene_name):
    """The NAME and the text after '=' of a ``--grid`` or ``--set`` item, NAME one of ``names``."""
    if "=" not in item:
        raise ValueError(f"{flag} {item}: write {form}")
    name, text = (s.strip() for s in item.split("=", 1))
    if name not in names:
        raise ValueError(
            f"{flag} {item}: unknown parameter '{name}' of scene {scene_name}; valid names: {', '.join(sorted(names))}"
        )
    return name, text


def parse_grid(items, module, scene_name):
    """``--grid NAME=V1,V2,...`` items -> {name: [values]} (values of the default's type), checked
    against the scene's parameters and NUMERICS; ValueError with one line on a bad item."""
    names = _valid_names(module)
    grid = {}
    for item in items:
        name, text = _name_and_text(
            "--grid", item, "NAME=V1,V2,..., e.g. --grid omega_ratio=0.9,1.0,1.1", names, scene_name
        )
        if name in grid:
            raise ValueError(f"--grid {name}: given twice; put all its values in one --grid {name}=V1,V2,...")
        texts = [t.strip() for t in text.split(",")]
        if not text.strip() or any(not t for t in texts):
            raise ValueError(f"--grid {item}: give one or more comma-separated values, e.g. --grid {name}=V1,V2")
        values = []
        for t in texts:
            try:
                v = coerce(name, t, names[name])
            except SceneError:
                raise ValueError(
                    f"--grid {item}: '{t}' is not a {type(names[name]).__name__} (the default of {name} is {names[name]!r})"
                ) from None
            if isinstance(v, float) and not math.isfinite(v):
                raise ValueError(f"--grid {item}: '{t}' is not a finite number")
            if name in CHOICES and v not in CHOICES[name]:
                raise ValueError(f"--grid {item}: {name}={t}: use one of {', '.join(CHOICES[name])}")
            if v in values:
                raise ValueError(f"--grid {item}: the value {t} is given twice")
            values.append(v)
        grid[name] = values
    return grid


def parse_sets(items, module, scene_name, grid):
    """``--set NAME=VALUE`` items -> {name: text}, names checked; a name both set and swept is refused."""
    names = _valid_names(module)
    out = {}
    for item in items:
        k, v = _name_and_text("--set", item, "NAME=VALUE, e.g. --set end_time=5", names, scene_name)
        if k in grid:
            raise ValueError(f"--set {k}: the sweep sets it per case (--grid {k}=...); drop one of the two")
        out[k] = v
    return out


def _folder_part(text):
    return re.sub(r"[^A-Za-z0-9._+=-]", "-", text)


def make_cases(grid, sets, extra=()):
    """The cartesian product of ``grid`` (in the order given, the last name varying fastest) over the
    fixed ``sets``; ``extra``: further (folder, overrides, tag) cases (the slosh ramps). Folders are
    named by the swept values (``omega_ratio=0.7``, ``nu=1e-06_X0=0.003``; ``case`` without a grid), so
    that a case keeps its folder when the grid around it changes (``--resume``)."""
    names = list(grid)
    cases, used = [], set()
    for index, combo in enumerate(itertools.product(*(grid[n] for n in names))):
        values = dict(zip(names, combo))
        folder = "_".join(_folder_part(f"{k}={format_value(v)}") for k, v in values.items()) or "case"
        base, k = folder, 2
        while folder in used:
            folder, k = f"{base}_{k}", k + 1
        used.add(folder)
        cases.append(Case(index, values, {**sets, **values}, folder))
    for folder, overrides, tag in extra:
        cases.append(Case(len(cases), {}, overrides, folder, tag=tag))
    return cases


def jsonable(params):
    """The parameters as summary.json stores them (the round trip through JSON)."""
    return json.loads(json.dumps(dict(params), default=json_default))


def build_cases(scene, cases):
    """Build every case's scene here, before anything runs: the scene's own checks (SceneError, with
    the case named) and each case's resolved parameters and dim."""
    for c in cases:
        try:
            s = load_scene(scene, c.overrides)
        except SceneError as e:
            raise SceneError(f"case {c.label()}: {e}") from None
        c.params, c.dim = jsonable(s.p), s.dim
    return cases


def batch_key(case):
    return (case.dim,) + tuple(json.dumps(case.params.get(k), sort_keys=True) for k in BATCH_KEYS)


def make_batches(cases, slots, batched=True):
    """Split ``cases`` into batches (lists of cases) for ``slots`` workers: cases that can share one
    Simulation (same :data:`BATCH_KEYS` and dim) form a group; the groups get batches in proportion to
    their size (at least one each, at most one a case, about ``slots`` in all), a group's cases dealt
    round-robin (case k to batch k mod b, as the former ``--workers``). ``batched=False``: one case a
    batch. Larger batches first."""
    if not batched:
        return [[c] for c in cases]
    groups = {}
    for c in cases:
        groups.setdefault(batch_key(c), []).append(c)
    groups = list(groups.values())
    counts = [1] * len(groups)
    while sum(counts) < slots:
        best = max(
            (g for g in range(len(groups)) if counts[g] < len(groups[g])),
            key=lambda g: len(groups[g]) / counts[g],
            default=None,
        )
        if best is None:
            break
        counts[best] += 1
    batches = []
    for g, b in zip(groups, counts):
        batches += [g[k::b] for k in range(b)]
    batches.sort(key=len, reverse=True)
    return batches


def completed(case, out_dir):
    """The case's summary.json, if its folder holds a completed run with the same parameters (else None)."""
    path = os.path.join(out_dir, case.folder, "summary.json")
    try:
        with open(path) as f:
            s = json.load(f)
    except (OSError, ValueError):
        return None
    if s.get("status") != "completed" or s.get("parameters") != case.params:
        return None
    if not os.path.isfile(os.path.join(out_dir, case.folder, "probes.csv")):
        return None
    return s
