"""Shared fixtures: noise-free plant variants and a quick experiment helper."""

import dataclasses

import pytest

from piezo_smc.plants.pea import PlantParams


@pytest.fixture(scope="session")
def plant():
    return PlantParams()


@pytest.fixture(scope="session")
def quiet_plant():
    """The default plant without sensor noise (deterministic error only)."""
    p = PlantParams()
    return dataclasses.replace(p, sensor=dataclasses.replace(p.sensor, noise_rms=0.0))
