"""Shared fixtures: every device test runs on the CPU, and on the first CUDA device when one is
present.

`DEVICES` is the one device list of the suite; `device` parametrises a test over it, `cuda_device`
skips without CUDA. Tests import the independent textbook references from tests/reference.py."""

import os
import sys

import pytest

os.environ.setdefault(
    "WARP_CACHE_PATH", os.path.join(os.path.dirname(__file__), "..", ".warp-cache")
)
sys.path.insert(0, os.path.dirname(__file__))  # `import reference` from any test module


def _devices():
    from fleetins.engine.devices import cuda_devices

    return ["cpu"] + cuda_devices()[:1]


DEVICES = _devices()


@pytest.fixture(params=DEVICES)
def device(request):
    return request.param


@pytest.fixture
def cuda_device():
    cuda = [d for d in DEVICES if d.startswith("cuda")]
    if not cuda:
        pytest.skip("no CUDA device")
    return cuda[0]
