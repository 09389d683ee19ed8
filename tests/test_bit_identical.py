"""Refactorings keep runs bit-identical: the sha256 of positions, velocities and pressures after a
few dozen steps of three runs (a 2D dam break, a batched sloshing pair, a 3D dam break), on the cpu
in f64 with the default model, against the hashes the code gave before the redesign of issue 30.
A change to the physics changes these on purpose: recompute them with
``python tests/test_bit_identical.py`` and say so in the commit."""

import hashlib
import sys

import numpy as np
import pytest

import taichi_mps as tm

L = 0.146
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
                },
            )
        ],
        40,
    ),
    "surface_depth": ([("dam_break", {"D": 0.02, "surface_depth": 0.5})], 40),
}

EXPECTED = {
    "dam_break": "74fdf9ac576f0b56609c126a1ac1a29aaf9b55551d89d801ce7609419643f8ad",
    "dam_break_3d": "cb995bb9181113884340276e4ca7fab4d575657b90b50b4a75bd7be7786b1ddc",
    "model_before": "f79eaabed15488a26030f1876aa541611203ff24fa5e18f8483519ee66fdee6b",
    "surface_depth": "4ec26a6e6a2f2bc1a408895f9d1fffcf8b7d3249478f8351e1223fdb492f0540",
    "slosh_pair": "e3f2012b3beb72d3efc8ed735246f4a651de8bf8a867bb3c4d1ae1ce1eefd9a1",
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
