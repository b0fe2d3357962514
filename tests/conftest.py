"""Shared fixtures: noise-free plant variants and a quick experiment helper; the design cache."""

import atexit
import dataclasses
import os
import shutil
import tempfile

import pytest

from piezo_smc.plants.pea import PlantParams

# Designs computed by the tests (and by the CLI runs they start, which inherit the variable) are
# cached in a folder of this session, never in the user's ~/.cache (`compare.design.cache_dir`).
os.environ["PIEZO_SMC_CACHE"] = tempfile.mkdtemp(prefix="piezo-smc-test-cache-")
atexit.register(shutil.rmtree, os.environ["PIEZO_SMC_CACHE"], True)


@pytest.fixture(scope="session")
def plant():
    return PlantParams()


@pytest.fixture(scope="session")
def quiet_plant():
    """The default plant without sensor noise (deterministic error only)."""
    p = PlantParams()
    return dataclasses.replace(p, sensor=dataclasses.replace(p.sensor, noise_rms=0.0))
