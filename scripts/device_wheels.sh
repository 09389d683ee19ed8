#!/usr/bin/env bash
# Fetch, on this machine, the wheels that a GPU machine of the device tool lacks, into .whl/ (ignored by
# git; the device run carries it: carry [".whl"]). That machine has Python 3.12 with numpy, rich,
# colorama, matplotlib, imageio, tqdm and pytest, but neither taichi nor dill, and no network.
# taichi 1.7.4's cp312 wheel is 56 MB, under the 64 MiB that a device run may carry with the repo.
# Also the Vulkan loader's Debian package into .gl/ (ignored too; carry [".whl", ".gl"]): if CUDA does not
# start there, device_check.sh falls back to Taichi's Vulkan backend on the NVIDIA driver, which needs it.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
mkdir -p .whl
python3 -m pip download -q --no-deps --only-binary=:all: --python-version 3.12 --implementation cp \
    --platform manylinux_2_27_x86_64 --platform manylinux2014_x86_64 -d .whl taichi==1.7.4 dill
if command -v apt-get >/dev/null 2>&1; then
    mkdir -p .gl /tmp/amd64/partial
    o="-oAPT::Architecture=amd64 -oAPT::Architectures=amd64 -oDir::State::Lists=/tmp/amd64"
    # shellcheck disable=SC2086
    { apt-get $o update -qq && (cd .gl && apt-get $o download -qq libvulkan1); } \
        || echo "apt-get download libvulkan1 failed: the Vulkan fallback will need the device's own loader" >&2
fi
ls -l .whl .gl 2>/dev/null
du -shc .whl .gl 2>/dev/null | tail -1
