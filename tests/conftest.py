import os

import pytest


def pytest_configure(config):
    # pytest-xdist workers compile kernels at the same time: each gets its own Taichi offline cache, so
    # that neither waits on (or warns about) the other's cache lock on stderr, which tests read.
    worker = os.environ.get("PYTEST_XDIST_WORKER")
    if worker:
        base = os.environ.get("TI_OFFLINE_CACHE_FILE_PATH") or os.path.join(
            os.path.expanduser("~"), ".cache", "taichi", "ticache"
        )
        os.environ["TI_OFFLINE_CACHE_FILE_PATH"] = os.path.join(base, f"pytest-{worker}")


def pytest_xdist_auto_num_workers(config):
    # one worker a core, at most four: each worker holds its own Taichi runtime and kernels
    return max(1, min(os.cpu_count() or 1, 4))


ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SCENES = os.path.join(ROOT, "scenes")


@pytest.fixture
def scene_path():
    return lambda name: os.path.join(SCENES, name)
