"""Shared fixtures: noise-free plant variants and a quick experiment helper; the design cache; untimed Hypothesis."""

import dataclasses
import os
from pathlib import Path

import pytest
from hypothesis import settings

from piezo_smc.plants.pea import PlantParams

# No test is timed (speed is the benchmark's business): Hypothesis's 200 ms deadline per example would make
# a property test's verdict depend on how busy the machine is.
settings.register_profile("untimed", deadline=None)
settings.load_profile("untimed")

# Designs computed by the tests (and by the CLI runs they start, which inherit the variable) are
# cached beside the checkout in .pytest_cache/ (git ignores it), never in the user's ~/.cache
# (`compare.run.design.cache_dir`); `make test-slow` reuses what `make test` computed. The key holds
# the code's digest, so an edit means a fresh search.
os.environ["PIEZO_SMC_CACHE"] = str(Path(__file__).resolve().parents[1] / ".pytest_cache" / "piezo-smc")


@pytest.fixture
def private_cache(tmp_path, monkeypatch):
    """An empty cache root of this test's own (0700, as `support.native.cache_folder` demands), in use."""
    root = tmp_path / "cache"
    root.mkdir(mode=0o700)
    monkeypatch.setenv("PIEZO_SMC_CACHE", str(root))
    return root


@pytest.fixture(scope="session")
def plant():
    return PlantParams()


@pytest.fixture(scope="session")
def quiet_plant():
    """The default plant without sensor noise (deterministic error only)."""
    p = PlantParams()
    return dataclasses.replace(p, sensor=dataclasses.replace(p.sensor, noise_rms=0.0))
