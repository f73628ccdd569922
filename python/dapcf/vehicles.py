"""Vehicle parameter files (configs/vehicles/*.yaml) → ``VehicleParams``."""
from __future__ import annotations

import os
from pathlib import Path
from typing import Union

from . import config, limits
from ._core import ConfigError, VehicleParams

DEFAULT_VEHICLE = "dapcf-250"


def vehicle_file(name_or_file: Union[str, os.PathLike]) -> Path:
    """Resolve a preset name (``dapcf-250``) or a path to a vehicle YAML file."""
    limits.check_path(name_or_file, "vehicle")
    p = Path(name_or_file)
    if p.suffix in (".yaml", ".yml") or p.exists():
        return p
    preset = config.CONFIG_DIR / "vehicles" / f"{name_or_file}.yaml"
    if "/" in str(name_or_file) or not preset.exists():
        names = sorted(f.stem for f in (config.CONFIG_DIR / "vehicles").glob("*.yaml"))
        raise ConfigError(f"vehicle: unknown preset {limits.shown(str(name_or_file))} (presets: {', '.join(names)})")
    return preset


def load_vehicle(name_or_file: Union[str, os.PathLike] = DEFAULT_VEHICLE) -> VehicleParams:
    """Validated vehicle parameters from a preset name or a YAML file."""
    path = vehicle_file(name_or_file)
    return config.in_file(path, lambda: config.build(VehicleParams, config.load_yaml(path), path="vehicle"))
