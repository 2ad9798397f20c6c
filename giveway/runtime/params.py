"""Service parameters: one YAML per service, validated by a pydantic model.

The defaults live in the service's own YAML next to its code (that file is the
documentation users copy); ``--params FILE`` replaces it, ``--set key=value``
overrides single entries (dotted keys for nested sections).
"""

from pathlib import Path
from typing import Any, TypeVar

import yaml
from pydantic import BaseModel, ValidationError

P = TypeVar("P", bound=BaseModel)


class ParamsError(ValueError):
    pass


def load_params(model: type[P], path: str | Path, overrides: list[str] | None = None) -> P:
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text()) or {}
    except FileNotFoundError:
        raise ParamsError(f"parameter file {path} does not exist") from None
    except yaml.YAMLError as exc:
        raise ParamsError(f"parameter file {path} is not valid YAML: {exc}") from None
    if not isinstance(data, dict):
        raise ParamsError(f"parameter file {path} must hold a mapping, not {type(data).__name__}")
    for item in overrides or []:
        key, sep, raw = item.partition("=")
        if not sep:
            raise ParamsError(f"override {item!r} must look like key=value")
        target = data
        *parents, leaf = key.strip().split(".")
        for part in parents:
            target = target.setdefault(part, {})
        target[leaf] = yaml.safe_load(raw)
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        problems = "; ".join(
            f"{'.'.join(str(p) for p in e['loc']) or '<root>'}: {e['msg']}" for e in exc.errors()
        )
        raise ParamsError(f"{path}: {problems}") from None


def params_table(model: type[BaseModel]) -> list[dict[str, Any]]:
    """Rows ``name, default, description`` for a README table (nested models flattened)."""
    rows: list[dict[str, Any]] = []

    def walk(m: type[BaseModel], prefix: str) -> None:
        for name, field in m.model_fields.items():
            ann = field.annotation
            if isinstance(ann, type) and issubclass(ann, BaseModel):
                walk(ann, f"{prefix}{name}.")
            else:
                rows.append({"name": prefix + name, "default": field.default, "description": field.description or ""})

    walk(model, "")
    return rows
