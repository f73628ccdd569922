"""Configuration: YAML files → the C++ params structs, with the same field names.

Every params struct bound from C++ (``VehicleParams``, ``SimulatorParams``, ...) is described
to pydantic by its own defaults, so the C++ struct stays the one definition of each field.
Unknown keys and values of the wrong type are errors naming the field; missing keys keep their
defaults; the struct's ``validate()`` then checks bounds and names the field and the bound.
Before a value is assigned it is checked against its plausible range in the one bounds table
(``configs/parameter_bounds.yaml``, :func:`bounds`) and, for integers, against the C++ field's
type; files are read through :mod:`dapcf.limits` (size, depth, aliases, encoding, special files).
Every failure is a :class:`dapcf.ConfigError` (a ``ValueError``) with the field path.
"""
from __future__ import annotations

import enum
import functools
import math
import os
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal, Mapping, Optional, Tuple, Union

import numpy as np
import pydantic
import yaml
from pydantic import ConfigDict, StrictBool, StrictFloat, StrictInt, StrictStr

from . import limits
from ._core import ConfigError
from .limits import shown

Number = Union[StrictInt, StrictFloat]


def _is_params_struct(value: Any) -> bool:
    return hasattr(value, "validate") and not isinstance(value, type) and _fields(type(value))


@functools.lru_cache(maxsize=None)
def _fields(cls: type) -> tuple[str, ...]:
    """The fields of a bound params struct, in declaration order: its one description
    (``__dapcf_fields__``, core/params.hpp), or for other bound structs their read-write
    attributes."""
    described = getattr(cls, "__dapcf_fields__", None)
    if described is not None:
        return tuple(name for name, _ in described)
    names = []
    for klass in reversed(cls.__mro__):
        for name, attr in vars(klass).items():
            if isinstance(attr, property) and attr.fset is not None and not name.startswith("_"):
                if name not in names:
                    names.append(name)
    return tuple(names)


def _annotation(value: Any) -> Any:
    if isinstance(value, bool):
        return StrictBool
    if isinstance(value, int) and not isinstance(value, enum.Enum) and not hasattr(value, "__members__"):
        return StrictInt
    if isinstance(value, float):
        return Number
    if isinstance(value, str):
        return StrictStr
    if hasattr(type(value), "__members__"):  # pybind11 enum
        return Literal[tuple(type(value).__members__.keys())]
    if isinstance(value, np.ndarray):
        n = value.size
        return Tuple[tuple([Number] * n)] if n > 0 else Tuple[()]
    if isinstance(value, (list, tuple)):
        if value and _is_params_struct(value[0]):
            return list[_schema(type(value[0]))]
        if value and isinstance(value[0], (list, tuple, np.ndarray)):
            return list[list[Number]]
        return list[Number]
    if _is_params_struct(value):
        return Optional[_schema(type(value))]
    raise TypeError(f"unsupported params field type {type(value)!r}")


@functools.lru_cache(maxsize=None)
def _schema(cls: type) -> type[pydantic.BaseModel]:
    default = cls()
    fields = {}
    for name in _fields(cls):
        fields[name] = (Optional[_annotation(getattr(default, name))], None)
    return pydantic.create_model(
        f"{cls.__name__}Schema", __config__=ConfigDict(extra="forbid"), **fields
    )


def _loc(path: str, loc: tuple) -> str:
    parts = [path] if path else []
    for item in loc:
        if isinstance(item, int):
            parts[-1 if parts else 0:] = [f"{parts[-1] if parts else ''}[{item}]"]
        elif item in ("function-after", "tuple", "list", "literal_error", "is-instance"):
            continue
        elif str(item).startswith(("int", "float", "bool", "str", "tuple[", "list[", "literal[")):
            continue
        else:
            parts.append(str(item))
    return ".".join(p for p in parts if p)


def _assign(obj: Any, data: Mapping[str, Any], path: str) -> None:
    for name, value in data.items():
        if value is None:
            continue
        field = f"{path}.{name}" if path else name
        current = getattr(obj, name)
        if _is_params_struct(current):
            sub = current
            _assign(sub, value, field)
            setattr(obj, name, sub)
            continue
        check_value(type(obj), name, value, field)
        if isinstance(current, list) and current and _is_params_struct(current[0]):
            items = []
            for i, item in enumerate(value):
                sub = type(current[0])()
                _assign(sub, item, f"{field}[{i}]")
                items.append(sub)
            setattr(obj, name, items)
        elif hasattr(type(current), "__members__"):
            setattr(obj, name, type(current).__members__[value])
        elif isinstance(current, np.ndarray):
            setattr(obj, name, np.asarray(value, dtype=float))
        elif isinstance(current, float):
            setattr(obj, name, float(value))
        else:
            setattr(obj, name, value)


def build(cls: type, data: Optional[Mapping[str, Any]] = None, path: str = "") -> Any:
    """Make ``cls()`` with fields overridden from ``data`` and validated.

    ``path`` prefixes field names in error messages (``vehicle.mass_kg``).
    """
    obj = cls()
    if data is None:
        data = {}
    if not isinstance(data, Mapping):
        raise ConfigError(f"{path or cls.__name__}: expected a mapping of fields, got {type(data).__name__}")
    bad = [k for k in data if not isinstance(k, str)]
    if bad:
        raise ConfigError(f"{path or cls.__name__}: field names must be strings, got {shown(bad[0])}")
    try:
        checked = _schema(cls).model_validate(dict(data))
    except pydantic.ValidationError as e:
        err = e.errors()[0]
        loc = limits.clip(_loc(path, tuple(err["loc"])), 200)
        kind = err["type"]
        if kind == "extra_forbidden":
            raise ConfigError(f"{loc}: unknown field") from None
        raise ConfigError(f"{loc}: {limits.clip(err['msg'].lower(), 120)} (got {shown(err.get('input'))})") from None
    _assign(obj, checked.model_dump(exclude_none=True), path)
    try:
        obj.validate()
    except ConfigError as e:
        raise ConfigError(f"{path}.{e}" if path else str(e)) from None
    return obj


def load_yaml(file: Union[str, os.PathLike]) -> Mapping[str, Any]:
    """Read a YAML mapping within the input limits (:mod:`dapcf.limits`); a missing, unreadable,
    special, oversized, binary, malformed or empty file is a ConfigError naming it."""
    name = limits.path_text(file)
    data = limits.parse_yaml(limits.read_text(file), name)
    if data is None:
        raise ConfigError(f"{name}: empty file (no fields; write {{}} for all defaults)")
    if not isinstance(data, Mapping):
        raise ConfigError(f"{name}: top level must be a mapping of fields, got {type(data).__name__}")
    return data


def in_file(file: Union[str, os.PathLike], load, *args, **kwargs):
    """``load(*args, **kwargs)`` with the file's name in front of any ConfigError that does not
    already start with it (a field error then names both: ``v.yaml: vehicle.mass_kg: ...``)."""
    name = limits.path_text(file)
    try:
        return load(*args, **kwargs)
    except ConfigError as e:
        text = str(e)
        raise ConfigError(text if text.startswith(name + ":") else f"{name}: {text}") from None


def to_dict(obj: Any) -> dict[str, Any]:
    """The fields of a params struct as plain Python values (for logs and --json)."""
    out: dict[str, Any] = {}
    for name in _fields(type(obj)):
        v = getattr(obj, name)
        if _is_params_struct(v):
            out[name] = to_dict(v)
        elif isinstance(v, list) and v and _is_params_struct(v[0]):
            out[name] = [to_dict(i) for i in v]
        elif hasattr(type(v), "__members__"):
            out[name] = v.name
        elif isinstance(v, np.ndarray):
            out[name] = v.tolist()
        else:
            out[name] = v
    return out


def _config_dir() -> Path:
    installed = Path(__file__).resolve().parent / "configs"  # wheel: configs/ installed beside us
    if installed.is_dir():
        return installed
    return Path(__file__).resolve().parents[2] / "configs"  # source tree (PYTHONPATH=python)


CONFIG_DIR = _config_dir()
BOUNDS_FILE = CONFIG_DIR / "parameter_bounds.yaml"


# ---- plausible ranges (configs/parameter_bounds.yaml) -----------------------------------------

@dataclass(frozen=True)
class Bound:
    """One entry of the bounds table: a closed range for numbers (each element of an array),
    a maximum item count for lists, a maximum length for strings, and why."""
    why: str
    lo: Optional[float] = None
    hi: Optional[float] = None
    items: Optional[int] = None
    chars: Optional[int] = None

    def text(self) -> str:
        parts = []
        if self.lo is not None:
            parts.append(f"[{_num(self.lo)}, {_num(self.hi)}]")
        if self.items is not None:
            parts.append(f"≤ {self.items} items")
        if self.chars is not None:
            parts.append(f"≤ {self.chars} characters")
        return ", ".join(parts)


def _num(x: float) -> str:
    if isinstance(x, int) and abs(x) > 10**6 and (x + 1) & x == 0:
        return f"2^{x.bit_length()}−1"
    return "inf" if x == math.inf else "−inf" if x == -math.inf else f"{x:g}"


@functools.lru_cache(maxsize=None)
def bounds() -> dict[str, dict[str, Bound]]:
    """The bounds table: ``{struct name: {field: Bound}}``."""
    raw = yaml.safe_load(BOUNDS_FILE.read_text(encoding="utf-8"))
    table: dict[str, dict[str, Bound]] = {}
    for struct, fields in raw.items():
        entries = {}
        for name, e in fields.items():
            if isinstance(e, list):
                lo, hi, why = e
                entries[name] = Bound(why=why, lo=lo, hi=hi)
            else:
                lo, hi = e.get("range", (None, None))
                entries[name] = Bound(why=e["why"], lo=lo, hi=hi, items=e.get("items"), chars=e.get("chars"))
            b = entries[name]
            if b.lo is not None and not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in (b.lo, b.hi)):
                raise ValueError(f"{BOUNDS_FILE}: {struct}.{name}: bounds must be numbers (YAML 1.1 writes 1.0e+8)")
        table[struct] = entries
    return table


def bound_of(cls: type, name: str) -> Optional[Bound]:
    return bounds().get(cls.__name__, {}).get(name)


def _check_number(x: Any, b: Optional[Bound], ints: Optional[tuple], field: str) -> None:
    if isinstance(x, bool) or not isinstance(x, (int, float)):
        return
    if isinstance(x, float):
        if math.isnan(x):
            raise ConfigError(f"{field}: must be a number, got nan")
        if math.isinf(x) and not (b is not None and (x == b.hi or x == b.lo)):
            raise ConfigError(f"{field}: must be finite, got {x}")
        if x != 0.0 and abs(x) < sys.float_info.min:
            raise ConfigError(f"{field}: subnormal number {x!r} (|x| < {sys.float_info.min:.3g}); use 0 or a normal value")
    if b is not None and b.lo is not None and not b.lo <= x <= b.hi:
        raise ConfigError(f"{field}: must be in [{_num(b.lo)}, {_num(b.hi)}], got {shown(x)} "
                          f"({limits.clip(b.why, 160)})")
    if ints is not None and not ints[0] <= x <= ints[1]:  # the table's bound fits the type (a test checks)
        raise ConfigError(f"{field}: {shown(x)} does not fit the field's integer type [{ints[0]}, {ints[1]}]")


def check_value(cls: type, name: str, value: Any, field: str) -> None:
    """Refuse ``value`` for ``cls.name`` if it is outside the field's bound (its range, item count
    or length) or its C++ integer type; ``field`` names it in the error."""
    b = bound_of(cls, name)
    ints = getattr(cls, "__dapcf_int_ranges__", {}).get(name)
    if isinstance(value, str):
        if b is not None and b.chars is not None and len(value) > b.chars:
            raise ConfigError(f"{field}: a string of {len(value)} characters (limit {b.chars}: {b.why})")
        return
    if isinstance(value, (list, tuple)):
        if b is not None and b.items is not None and len(value) > b.items:
            raise ConfigError(f"{field}: {len(value)} items (limit {b.items}: {limits.clip(b.why, 160)})")
        for i, x in enumerate(value):
            _check_number(x, b, ints, f"{field}[{i}]")
        return
    _check_number(value, b, ints, field)


# ---- parameter reference (docs/parameters.md) -------------------------------------------------

def _type_name(value: Any) -> str:
    if isinstance(value, bool):
        return "bool"
    if hasattr(type(value), "__members__"):
        return " \\| ".join(type(value).__members__)
    if isinstance(value, int):
        return "int"
    if isinstance(value, float):
        return "float"
    if isinstance(value, str):
        return "str"
    if isinstance(value, np.ndarray):
        return f"float[{value.size}]"
    if isinstance(value, list):
        return f"list of {type(value[0]).__name__}" if value else "list"
    return type(value).__name__


def _default_text(value: Any) -> str:
    if hasattr(type(value), "__members__"):
        return value.name
    if isinstance(value, np.ndarray):
        return "[" + ", ".join(f"{x:g}" for x in value.ravel()) + "]"
    if isinstance(value, float):
        return f"{value:g}"
    if isinstance(value, list):
        return f"{len(value)} item(s)" if value else "[]"
    return str(value)


def parameter_reference() -> str:
    """docs/parameters.md: every field of every params struct reachable from a mission file
    (FlightParams), a tunnel or scene file, and the vehicle link, from the structs' own
    descriptions and defaults."""
    from . import _core

    roots = [("params", _core.FlightParams), ("tunnel file", _core.TunnelSpec), ("scene file", _core.RoomSpec),
             ("vehicle link", _core.CompanionLinkParams), ("simulated MAVLink vehicle", _core.MavlinkSimVehicleParams)]
    seen: dict[type, str] = {}
    order: list[tuple[type, str]] = []

    def walk(cls: type, path: str) -> None:
        if cls in seen:
            return
        seen[cls] = path
        order.append((cls, path))
        default = cls()
        for name in _fields(cls):
            v = getattr(default, name)
            if _is_params_struct(v):
                walk(type(v), f"{path}.{name}")
            elif isinstance(v, list) and v and _is_params_struct(v[0]):
                walk(type(v[0]), f"{path}.{name}[]")
    for label, cls in roots:
        walk(cls, label)
    for cls in (_core.BoxSpec, _core.FanSpec, _core.OpeningSpec, _core.WallSpec, _core.ProfilePoint):
        walk(cls, f"(items of a {cls.__name__} list)")
    lines = ["# Parameter reference", "",
             "Generated by `python -m dapcf.config docs --out docs/parameters.md` from each struct's one",
             "description (`describe()`, cpp/include/dapcf/core/params.hpp); do not edit by hand. A mission",
             "file's `params` holds `FlightParams`; tunnel and scene files hold `TunnelSpec` and `RoomSpec`.",
             "Field names are the YAML keys. The bound column is the field's plausible range (or item",
             "count or length) from the one bounds table `configs/parameter_bounds.yaml`, with the reason;",
             "values outside it are refused before they reach C++ (docs/inputs.md). Booleans, choices and",
             "nested structs are bounded by their type. Each struct's `validate()` then checks the relations",
             "between fields; every error names the file and the field.", ""]
    for cls, path in order:
        described = dict(getattr(cls, "__dapcf_fields__", ()))
        default = cls()
        lines += [f"## {cls.__name__}", "", f"YAML path: `{path}`", "", "| field | type | default | bound | meaning |",
                  "|---|---|---|---|---|"]
        for name in _fields(cls):
            v = getattr(default, name)
            doc = described.get(name, "").replace("|", "\\|")
            kind = "nested" if _is_params_struct(v) else _type_name(v)
            dflt = "" if _is_params_struct(v) else _default_text(v).replace("|", "\\|")
            b = bound_of(cls, name)
            bound = f"{b.text()}: {b.why}".replace("|", "\\|") if b is not None else ""
            lines.append(f"| `{name}` | {kind} | {dflt} | {bound} | {doc} |")
        lines.append("")
    return "\n".join(lines)


def main(argv: Optional[list] = None) -> int:
    import argparse
    import sys

    ap = argparse.ArgumentParser(prog="python -m dapcf.config", description="Parameter tools.")
    sub = ap.add_subparsers(dest="cmd", required=True)
    d = sub.add_parser("docs", help="write the parameter reference (markdown)")
    d.add_argument("--out", metavar="FILE", help="write here instead of stdout")
    d.add_argument("--check", action="store_true", help="exit 1 if FILE differs from the generated text")
    args = ap.parse_args(argv)
    text = parameter_reference()
    if args.out is None:
        sys.stdout.write(text)
        return 0
    path = Path(args.out)
    if args.check:
        same = path.exists() and path.read_text() == text
        if not same:
            print(f"dapcf.config: {path} is out of date (python -m dapcf.config docs --out {path})", file=sys.stderr)
        return 0 if same else 1
    path.write_text(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())


def merge_nested(base: Mapping[str, Any], over: Optional[Mapping[str, Any]]) -> dict:
    """``over`` on top of ``base``, nested mappings merged key by key (``over`` wins)."""
    out = dict(base)
    for k, v in (over or {}).items():
        out[k] = merge_nested(out[k], v) if isinstance(v, Mapping) and isinstance(out.get(k), Mapping) else v
    return out
