"""Vehicle realisations (configs/realisations.yaml): the spreads of the simulated plant around
the nominal vehicle, by profile name (``exact``, ``typical``, ``worn``).

A profile becomes ``SimulatorParams.realisation`` (a ``RealisationProfile``); the simulator draws
the flight's own plant from it and the flight seed at reset, and :func:`drawn` draws the same
plant here, for the ``--json`` summary and the flight log, so a failure can be replayed.
"""
from __future__ import annotations

from typing import Any, Mapping

from . import config, limits
from ._core import ConfigError, RealisationProfile, VehicleParams, draw_realisation

DEFAULT_REALISATION = "typical"
PROFILES_FILE = config.CONFIG_DIR / "realisations.yaml"


def _profiles() -> Mapping[str, Any]:
    return config.load_yaml(PROFILES_FILE)


def profile_names() -> list[str]:
    return list(_profiles())


def profile_fields(name: str) -> dict:
    """The profile's fields as written in the file (unknown names are a ConfigError)."""
    profiles = _profiles()
    if name not in profiles:
        raise ConfigError(f"realisation: unknown profile {limits.shown(name)} (profiles in {PROFILES_FILE.name}: "
                          f"{', '.join(profiles)})")
    data = profiles[name] or {}
    config.build(RealisationProfile, data, path=f"realisation.{name}")  # validates
    return dict(data)


def load_profile(name: str) -> RealisationProfile:
    return config.build(RealisationProfile, profile_fields(name), path=f"realisation.{name}")


def drawn(vehicle: VehicleParams, profile: RealisationProfile, seed: int) -> dict:
    """The plant a flight with this vehicle, profile and seed flies (plain values)."""
    return draw_realisation(vehicle, profile, int(seed))


merge = config.merge_nested
