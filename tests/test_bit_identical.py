"""Refactorings keep runs bit-identical: the sha256 of positions, velocities and pressures after a
few dozen steps of a 2D dam break, a batched sloshing pair and a 3D dam break with the default model,
the model before issue 17, surface_depth and the hyperviscosity's former wall mode, on the cpu in f64.
The hashes were taken before the redesign of issue 30 (walls_dirichlet is that redesign's dam_break)
again when the default became hyperviscosity_walls=neumann (issue 29), and when the split's dry
corner walls (no fluid within r_e) began to read P = 0 (issue 29: the pressures of those particles and,
through the solver's warm start, the rest at its tolerance changed; model_before and slosh_pair have no
such corner and kept theirs), and when the default became surface_gradient=corrected with
hyperviscosity_time=0.03 (issue 29: dam_break, slosh_pair and dam_break_3d recomputed; the runs of the
models before now name those two options, and the former default's dam break kept its hash as
default_2026_12_21). A change to the physics
changes them on purpose: recompute them with ``python tests/test_bit_identical.py`` and say so in the
commit."""

import hashlib
import sys

import numpy as np
import pytest

import taichi_mps as tm

L = 0.146
#: the surface gradient and the hyperviscosity's time scale of the defaults before 2026-12-22
MPS_SURFACE = {"surface_gradient": "mps", "hyperviscosity_time": 0.0}
RUNS = {
    "dam_break": ([("dam_break", {"D": 0.02})], 40),
    "slosh_pair": ([("slosh", {"D": 0.03, "omega_ratio": r}) for r in (0.9, 1.1)], 40),
    "dam_break_3d": ([("dam_break_3d", {"D": L / 6, "depth": 3 * L / 6, "dt": 0.0025})], 20),
    # the model before issue 17 (the validation's side-by-side row) and the surface-depth option
    "model_before": (
        [
            (
                "dam_break",
                {
                    "D": 0.02,
                    "pressure_split": False,
                    "source": "density",
                    "hyperviscosity": 0,
                    "split_surface_plain": False,
                    "surface_gradient": "mps",
                    "weight_core": 0,
                },
            )
        ],
        40,
    ),
    "surface_depth": ([("dam_break", {"D": 0.02, "surface_depth": 0.5, **MPS_SURFACE})], 40),
    # the default before hyperviscosity_walls=neumann (issue 29)
    "walls_dirichlet": ([("dam_break", {"D": 0.02, "hyperviscosity_walls": "dirichlet", **MPS_SURFACE})], 40),
    # the default before the corrected surface gradient and the fixed-scale hyperviscosity (issue 29)
    "default_2026_12_21": ([("dam_break", {"D": 0.02, **MPS_SURFACE})], 40),
}

EXPECTED = {
    "dam_break": "8b5e8590f3aafa24856e65c607cb76a296a14a25586342da30812d1f50d57e23",
    "dam_break_3d": "2b62aaffb5c6c3da100f4d8f599a7a0427a1cc2fdfe0c42e1fb39b56e7674f17",
    "model_before": "f79eaabed15488a26030f1876aa541611203ff24fa5e18f8483519ee66fdee6b",
    "surface_depth": "55ef51a207f9f6d0b03ba88aba3921c77c9a2abe9b6cbc3ffc33c58b55e9a9cc",
    "walls_dirichlet": "73324c0b161b1d12e1872d5269cbcab715f76e0b9e2faea2aae11e53d642a3ac",
    "slosh_pair": "f51ea6719694d04fa1792603756165ca1232374158baea81d5d2e3a676925661",
    "default_2026_12_21": "13d392ee17ef291c33a5ff505f5d6118d7349f844bbf928d1b88d3c5dd4de431",
}


def run_hash(name):
    cases, steps = RUNS[name]
    scenes = [tm.load_scene(s, ov) for s, ov in cases]
    sim = tm.Simulation(scenes if len(scenes) > 1 else scenes[0], arch="cpu", precision="f64")
    sim.step(steps)
    h = hashlib.sha256()
    for a in (sim.positions(), sim.velocities(), sim.pressures()):
        h.update(np.ascontiguousarray(a, np.float64).tobytes())
    return h.hexdigest()


@pytest.mark.parametrize("name", sorted(RUNS))
def test_run_is_bit_identical(name):
    assert run_hash(name) == EXPECTED[name]


if __name__ == "__main__":
    for name in sorted(RUNS) if len(sys.argv) < 2 else sys.argv[1:]:
        print(f'    "{name}": "{run_hash(name)}",')
