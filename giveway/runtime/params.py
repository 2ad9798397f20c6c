"""Service parameters: every default in the package's YAML, a pydantic model for the rest.

A parameter model (``YamlParams``) declares types, bounds and ``[unit] text`` descriptions
and no default values: what a caller leaves out is read from its YAML (``defaults_file``,
section ``defaults_at``). Ego's capabilities are declared once, in the vehicle's YAML
(giveway/runtime/vehicle.yaml); a service field made with ``vehicle_field`` takes its
default from there. ``load_params`` reads the package's YAML, merges the user's file
(``--params FILE``) over it, then ``--set key=value`` overrides (dotted keys for nested
sections; ``vehicle.KEY`` sets a capability for every field that reads it).
"""

import copy
from collections.abc import Iterator, Mapping
from functools import cache
from pathlib import Path
from typing import Any, ClassVar, TypeVar, get_args, get_origin

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

VEHICLE = "vehicle"  # the section of user data and the json_schema_extra key of a vehicle field


class ParamsError(ValueError):
    """A parameter file or override that cannot be read or does not validate."""


class YamlParams(BaseModel):
    """A parameter model whose defaults are the section ``defaults_at`` of ``defaults_file``."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    defaults_file: ClassVar[Path]
    defaults_at: ClassVar[tuple[str, ...]] = ()
    # the model of the vehicle's capabilities that this model's vehicle fields read
    vehicle_model: ClassVar[type["YamlParams"] | None] = None

    @classmethod
    def defaults(cls) -> dict[str, Any]:
        """Every field's default: its YAML section, and vehicle fields from the vehicle's YAML."""
        values = copy.deepcopy(_section(cls.defaults_file, cls.defaults_at))
        if cls.vehicle_model is not None:
            vehicle = cls.vehicle_model.defaults()
            values.update({name: vehicle[key] for name, key in vehicle_fields(cls).items()})
        return values

    @model_validator(mode="before")
    @classmethod
    def _fill_defaults(cls, data: Any) -> Any:
        if isinstance(data, Mapping):
            return {**cls.defaults(), **data}
        return data


P = TypeVar("P", bound=YamlParams)


def vehicle_field(key: str, **kwargs: Any) -> Any:
    """A field whose default is the vehicle's ``key`` (its own bounds and description apply)."""
    return Field(json_schema_extra={VEHICLE: key}, **kwargs)


def vehicle_fields(model: type[BaseModel]) -> dict[str, str]:
    """``field name -> vehicle key`` of the fields of ``model`` made with ``vehicle_field``."""
    out = {}
    for name, field in model.model_fields.items():
        extra = field.json_schema_extra
        if isinstance(extra, dict) and VEHICLE in extra:
            out[name] = str(extra[VEHICLE])
    return out


def nested_models(model: type[BaseModel]) -> Iterator[tuple[str, type[BaseModel], bool]]:
    """``(name, model, is_dict)`` of each field holding a model or a ``dict[str, model]``."""
    for name, field in model.model_fields.items():
        ann = field.annotation
        if isinstance(ann, type) and issubclass(ann, BaseModel):
            yield name, ann, False
        elif get_origin(ann) is dict:
            value = get_args(ann)[1]
            if isinstance(value, type) and issubclass(value, BaseModel):
                yield name, value, True


def load_params(model: type[P], path: str | Path | None = None, overrides: list[str] | None = None) -> P:
    """The package's defaults, the user's file ``path`` merged over them, then ``overrides``."""
    source = f"{Path(path) if path is not None else model.defaults_file}{' + --set' if overrides else ''}"
    data = copy.deepcopy(_section(model.defaults_file, ()))
    if path is not None:
        data = _merge(data, _read(Path(path)))
    for item in overrides or []:
        key, sep, raw = item.partition("=")
        if not sep:
            raise ParamsError(f"override {item!r} must look like key=value")
        target = data
        *parents, leaf = key.strip().split(".")
        for part in parents:
            target = target.setdefault(part, {})
            if not isinstance(target, dict):
                raise ParamsError(f"override {item!r}: {part} is not a section")
        target[leaf] = yaml.safe_load(raw)
    vehicle_model = _vehicle_model(model)
    if vehicle_model is not None:
        vehicle = _validate(vehicle_model, data.pop(VEHICLE, {}), source, prefix=f"{VEHICLE}.")
        _give_vehicle(model, data, vehicle.model_dump())
    return _validate(model, data, source)


def params_table(model: type[BaseModel]) -> list[dict[str, Any]]:
    """Rows ``name, unit, text, default, vehicle`` of every leaf parameter (nested flattened;
    a ``dict[str, model]`` as ``name.<profile>.field``, its default the model's own)."""
    rows: list[dict[str, Any]] = []

    def walk(m: type[BaseModel], prefix: str) -> None:
        nested = {name: (sub, is_dict) for name, sub, is_dict in nested_models(m)}
        defaults = m.defaults() if issubclass(m, YamlParams) else {}
        keys = vehicle_fields(m)
        for name, field in m.model_fields.items():
            if name in nested:
                sub, is_dict = nested[name]
                walk(sub, f"{prefix}{name}.<profile>." if is_dict else f"{prefix}{name}.")
                continue
            unit, _, text = (field.description or "").partition("] ")
            rows.append(
                {
                    "name": prefix + name,
                    "unit": unit[1:] if unit.startswith("[") else "",
                    "text": text,
                    "default": defaults.get(name),
                    "vehicle": keys.get(name),
                }
            )

    walk(model, "")
    return rows


def _read(path: Path) -> dict[str, Any]:
    try:
        data = yaml.safe_load(Path(path).read_text()) or {}
    except FileNotFoundError:
        raise ParamsError(f"parameter file {path} does not exist") from None
    except yaml.YAMLError as exc:
        raise ParamsError(f"parameter file {path} is not valid YAML: {exc}") from None
    if not isinstance(data, dict):
        raise ParamsError(f"parameter file {path} must hold a mapping, not {type(data).__name__}")
    return data


@cache
def _package_yaml(path: Path) -> dict[str, Any]:
    """A package's defaults file, read once; callers deep-copy what they change."""
    return _read(path)


def _section(path: Path, at: tuple[str, ...]) -> dict[str, Any]:
    data = _package_yaml(Path(path).resolve())
    for part in at:
        data = data[part]
    return data


def _merge(base: dict[str, Any], over: Mapping[str, Any]) -> dict[str, Any]:
    for key, value in over.items():
        if isinstance(value, Mapping) and isinstance(base.get(key), dict):
            _merge(base[key], value)
        else:
            base[key] = copy.deepcopy(value)
    return base


def _vehicle_model(model: type[BaseModel]) -> type[YamlParams] | None:
    found = getattr(model, "vehicle_model", None)
    for _, sub, _ in nested_models(model):
        found = found or _vehicle_model(sub)
    return found


def _give_vehicle(model: type[BaseModel], data: dict[str, Any], vehicle: dict[str, Any]) -> None:
    """Each vehicle field of ``model`` (and of its sections) not set in ``data`` gets the vehicle's value."""
    for name, key in vehicle_fields(model).items():
        data.setdefault(name, vehicle[key])
    for name, sub, is_dict in nested_models(model):
        section = data.get(name)
        if not is_dict and isinstance(section, dict):
            _give_vehicle(sub, section, vehicle)


def _validate(model: type[P], data: Any, source: str, prefix: str = "") -> P:
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        problems = "; ".join(f"{_where(prefix, e['loc'])}: {e['msg']}" for e in exc.errors())
        raise ParamsError(f"{source}: {problems}") from None


def _where(prefix: str, loc: tuple[Any, ...]) -> str:
    name = ".".join(str(p) for p in loc)
    return f"{prefix}{name}" if name else (prefix.rstrip(".") or "<root>")
