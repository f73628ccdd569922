"""Tunnel and scene files → validated C++ specs and worlds.

Tunnel files (``configs/tunnels/*.yaml``, DESIGN §7) describe a ``TunnelSpec``: a centre line of
``pieces`` (straight / arc / sloped), a cross-section ``width_m``/``height_m`` or a varying
``profile``, and optional ``boxes``, ``fans`` and ``openings``. Scene files
(``configs/scenes/*.yaml``) describe a ``RoomSpec``: floor, optional ceiling, ``walls``, ``boxes``,
``fans``. Field names are the C++ ones; unknown keys, wrong types and out-of-range values are
:class:`dapcf.ConfigError` naming the field (``tunnel.pieces[0].radius_m``).
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Mapping, Optional, Union

from . import config, limits
from ._core import (
    BoxSpec,
    ConfigError,
    Corridor,
    CorridorSpec,
    FanSpec,
    OpeningSpec,
    ProfilePoint,
    RoomSpec,
    TunnelPiece,
    TunnelSpec,
    WallSpec,
    World,
)

PathLike = Union[str, os.PathLike]

TUNNEL_DIR = config.CONFIG_DIR / "tunnels"
SCENE_DIR = config.CONFIG_DIR / "scenes"

_TUNNEL_LISTS = {"pieces": TunnelPiece, "profile": ProfilePoint, "boxes": BoxSpec, "fans": FanSpec,
                 "openings": OpeningSpec}
_ROOM_LISTS = {"walls": WallSpec, "boxes": BoxSpec, "fans": FanSpec}


def tunnel_names() -> list[str]:
    return sorted(p.stem for p in TUNNEL_DIR.glob("*.yaml"))


def scene_names() -> list[str]:
    return sorted(p.stem for p in SCENE_DIR.glob("*.yaml"))


# The longest mission (MissionParams.max_duration_s ≤ 3600 s) at the fastest fixed speed
# (FlightParams.fixed_speed_m_s ≤ 10 m/s) covers 36 km; a longer centre line cannot be flown, and
# the log and the figures sample the centre line every few centimetres.
MAX_CENTRE_LINE_M = 36_000.0


def _resolve(name_or_file: PathLike, folder: Path, what: str) -> Path:
    limits.check_path(name_or_file, what)
    p = Path(name_or_file)
    if p.suffix in (".yaml", ".yml") or p.exists():
        if not p.exists() and not p.is_symlink():
            raise ConfigError(f"{what}: no such file '{limits.path_text(p)}'")
        return p
    preset = folder / f"{name_or_file}.yaml"
    if "/" in str(name_or_file) or not preset.exists():
        names = sorted(f.stem for f in folder.glob("*.yaml"))
        raise ConfigError(f"{what}: unknown preset {limits.shown(str(name_or_file))} (presets: {', '.join(names)})")
    return preset


def _build(cls: type, lists: Mapping[str, type], data: Mapping[str, Any], path: str) -> Any:
    """``config.build`` for a struct whose fields include lists of structs."""
    if not isinstance(data, Mapping):
        raise ConfigError(f"{path}: expected a mapping of fields, got {type(data).__name__}")
    scalars = {k: v for k, v in data.items() if k not in lists}
    spec = config.build(cls, scalars, path)
    for name, item_cls in lists.items():
        if name not in data or data[name] is None:
            continue
        items = data[name]
        if not isinstance(items, list):
            raise ConfigError(f"{path}.{name}: expected a list, got {type(items).__name__}")
        config.check_value(cls, name, items, f"{path}.{name}")
        setattr(spec, name, [config.build(item_cls, item, f"{path}.{name}[{i}]") for i, item in enumerate(items)])
    try:
        spec.validate()
    except ConfigError as e:
        raise ConfigError(f"{path}.{e}") from None
    return spec


def _centre_line_m(spec: Any) -> float:
    import math

    from ._core import PieceKind

    return sum(p.radius_m * math.radians(p.angle_deg) if p.kind == PieceKind.arc else p.length_m for p in spec.pieces)


def _check_length(spec: Any, path: str) -> Any:
    length = _centre_line_m(spec)
    if length > MAX_CENTRE_LINE_M:
        raise ConfigError(f"{path}.pieces: centre line of {length:.4g} m (limit {MAX_CENTRE_LINE_M:g} m: the longest "
                          f"mission, 3600 s at 10 m/s)")
    return spec


def _tunnel_file_data(path: Path) -> Mapping[str, Any]:
    """A tunnel file's mapping; it must list its pieces (an empty or piece-less file is refused
    rather than silently becoming the default tunnel)."""
    data = config.load_yaml(path)
    if data.get("pieces") is None:
        raise ConfigError("tunnel.pieces: required (a tunnel file lists its centre line's pieces)")
    return data


def tunnel_from_mapping(data: Mapping[str, Any], path: str = "tunnel") -> TunnelSpec:
    return _check_length(_build(TunnelSpec, _TUNNEL_LISTS, data, path), path)


def room_from_mapping(data: Mapping[str, Any], path: str = "scene") -> RoomSpec:
    return _build(RoomSpec, _ROOM_LISTS, data, path)


def load_tunnel(name_or_file: PathLike) -> TunnelSpec:
    """A validated ``TunnelSpec`` from a preset name (``straight``, ``sloped``, ``curved``) or a file."""
    path = _resolve(name_or_file, TUNNEL_DIR, "tunnel")
    return config.in_file(path, lambda: tunnel_from_mapping(_tunnel_file_data(path), "tunnel"))


def load_corridor(name_or_file: PathLike) -> Corridor:
    """The ``Corridor`` (centre line, projection, cross-section) of a tunnel preset or file.

    The file is a tunnel file: its simulated-world fields (``boxes``, ``fans``, ``openings``,
    ``ground_outside``, ``name``) are allowed and left out, the corridor's fields are checked as
    for a tunnel, and any other key is an error (``tunnel.bogus: unknown field``).
    """
    path = _resolve(name_or_file, TUNNEL_DIR, "tunnel")

    def load() -> Corridor:
        data = _tunnel_file_data(path)
        world_only = set(config._fields(TunnelSpec)) - set(config._fields(CorridorSpec))
        corridor = {k: v for k, v in data.items() if k not in world_only}
        spec = _build(CorridorSpec, {"pieces": TunnelPiece, "profile": ProfilePoint}, corridor, "tunnel")
        return Corridor(_check_length(spec, "tunnel"))
    return config.in_file(path, load)


def load_scene(name_or_file: PathLike) -> RoomSpec:
    """A validated ``RoomSpec`` from a scene preset (``wall-room``, ``circle-room``, ...) or a file."""
    path = _resolve(name_or_file, SCENE_DIR, "scene")
    return config.in_file(path, lambda: room_from_mapping(config.load_yaml(path), "scene"))


def make_world(tunnel: Optional[PathLike] = None, tunnel_file: Optional[PathLike] = None,
               scene: Optional[PathLike] = None) -> World:
    """The ``World`` of exactly one of a tunnel preset, a tunnel file or a scene."""
    given = [x for x in (tunnel, tunnel_file, scene) if x is not None]
    if len(given) != 1:
        raise ConfigError("world: give exactly one of tunnel, tunnel_file, scene")
    if scene is not None:
        return World(load_scene(scene))
    return World(load_tunnel(tunnel if tunnel is not None else tunnel_file))
