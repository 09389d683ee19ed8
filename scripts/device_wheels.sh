#!/usr/bin/env bash
# Fetch, on this machine, the wheels that a GPU machine of the device tool lacks, into .whl/ (ignored by
# git; the device run carries it: carry [".whl"]). That machine has Python 3.12 with numpy, rich,
# colorama, matplotlib, imageio, tqdm and pytest, but neither taichi nor dill, and no network.
# taichi 1.7.4's cp312 wheel is 56 MB, under the 64 MiB that a device run may carry with the repo.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
mkdir -p .whl
python3 -m pip download -q --no-deps --only-binary=:all: --python-version 3.12 --implementation cp \
    --platform manylinux_2_27_x86_64 --platform manylinux2014_x86_64 -d .whl taichi==1.7.4 dill
ls -l .whl
du -sh .whl
