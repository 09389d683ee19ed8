"""``python -m taichi_mps.sweep [SCENE] --grid NAME=V1,V2,...``: a sweep of any scene over any of its
parameters, on Dask (default: the slosh scene's 17 ω/ω₁, the study's Fig. 3;
:mod:`taichi_mps.studies.sweep.cli`, docs/sweeps.md)."""

import sys

from .studies.sweep.cli import main

if __name__ == "__main__":
    sys.exit(main())
