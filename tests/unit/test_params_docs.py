"""Every parameter set: its YAML, its pydantic model and its README table agree.

The README table of each set has the header ``| name | unit | default | meaning | why this
default |``: ``name`` the dotted parameter in backticks (``noise.<profile>.KEY`` for a named
profile), ``unit`` the bracket of the model's description (``-`` or ``count`` for none),
``default`` the YAML value (``VALUE (vehicle.KEY)`` where it is ego's capability from the
vehicle's YAML), ``meaning`` the description's text (``|`` written ``\\|``), then the reason.
"""

import re
from pathlib import Path

import pytest
import yaml
from pydantic import BaseModel

from giveway.runtime.params import ParamsError, YamlParams, load_params, nested_models, params_table
from giveway.runtime.vehicle import VehicleParams
from giveway.services.fsm.params import FsmParams
from giveway.services.map.params import MapParams
from giveway.services.prediction.params import PredictionParams
from giveway.services.yield_decider.params import DeciderParams
from giveway.sim.params import SimParams

REPO = Path(__file__).resolve().parents[2]
SETS: dict[str, tuple[type[YamlParams], Path]] = {
    "map": (MapParams, REPO / "services" / "map" / "README.md"),
    "prediction": (PredictionParams, REPO / "services" / "prediction" / "README.md"),
    "yield_decider": (DeciderParams, REPO / "services" / "yield_decider" / "README.md"),
    "fsm": (FsmParams, REPO / "services" / "fsm" / "README.md"),
    "sim": (SimParams, REPO / "giveway" / "sim" / "README.md"),
    "vehicle": (VehicleParams, REPO / "giveway" / "runtime" / "README.md"),
}
HEADER = "| name | unit | default | meaning | why this default |"
DESCRIPTION = re.compile(r"^\[([^\]\s][^\]]*)\] \S")


def readme_rows(readme: Path) -> dict[str, list[str]]:
    lines = readme.read_text().splitlines()
    assert lines.count(HEADER) == 1, f"{readme}: one parameter table with the header {HEADER}"
    start = lines.index(HEADER) + 2
    rows: dict[str, list[str]] = {}
    for line in lines[start:]:
        if not line.startswith("|"):
            break
        cells = [c.strip().replace("\\|", "|") for c in re.split(r"(?<!\\)\|", line)[1:-1]]
        assert len(cells) == 5, f"{readme}: {line}"
        name = cells[0].strip("`")
        assert name not in rows, f"{readme}: {name} twice"
        rows[name] = cells[1:]
    return rows


def yaml_names(data: dict, model: type[BaseModel], prefix: str = "") -> set[str]:
    """Dotted names the YAML sets, a named profile's keys as ``name.<profile>.KEY``."""
    nested = {name: (sub, is_dict) for name, sub, is_dict in nested_models(model)}
    names: set[str] = set()
    for key, value in data.items():
        if key in nested and nested[key][1]:
            for profile in value.values():
                names |= yaml_names(profile, nested[key][0], f"{prefix}{key}.<profile>.")
        elif key in nested:
            names |= yaml_names(value, nested[key][0], f"{prefix}{key}.")
        else:
            names.add(prefix + key)
    return names


def every_model(model: type[BaseModel]) -> list[type[BaseModel]]:
    return [model, *(m for _, sub, _ in nested_models(model) for m in every_model(sub))]


@pytest.mark.parametrize("name", sorted(SETS))
def test_the_model_declares_no_defaults_and_every_description_has_a_unit(name: str) -> None:
    model, _ = SETS[name]
    for m in every_model(model):
        for field_name, field in m.model_fields.items():
            assert field.is_required(), f"{m.__name__}.{field_name} has a default in the model"
            assert DESCRIPTION.match(field.description or ""), (
                f"{m.__name__}.{field_name}: description must read '[unit] text'"
            )


@pytest.mark.parametrize("name", sorted(SETS))
def test_the_yaml_sets_every_parameter_but_the_vehicles_and_validates(name: str) -> None:
    model, _ = SETS[name]
    rows = params_table(model)
    data = yaml.safe_load(model.defaults_file.read_text())
    own = {r["name"] for r in rows if r["vehicle"] is None}
    assert yaml_names(data, model) == own
    assert load_params(model, model.defaults_file) == load_params(model) == model()
    vehicle = VehicleParams()
    for row in rows:
        if row["vehicle"] is not None:
            assert row["default"] == getattr(vehicle, row["vehicle"]), row["name"]


@pytest.mark.parametrize("name", sorted(SETS))
def test_the_readme_table_has_every_parameter_with_the_models_unit_text_and_the_yamls_default(
    name: str,
) -> None:
    model, readme = SETS[name]
    rows = readme_rows(readme)
    expected = params_table(model)
    assert set(rows) == {r["name"] for r in expected}, f"{readme}: the table's names"
    for row in expected:
        unit, default, meaning, why = rows[row["name"]]
        assert unit == row["unit"], f"{readme}: unit of {row['name']}"
        assert meaning == row["text"], f"{readme}: meaning of {row['name']} (the model's description)"
        assert why, f"{readme}: why {row['name']} has its default"
        default = default.replace("`", "")
        if row["vehicle"] is not None:
            value, sep, key = default.partition(" (vehicle.")
            assert sep and key == f"{row['vehicle']})", f"{readme}: {row['name']} is vehicle.{row['vehicle']}"
            default = value
        assert yaml.safe_load(default) == row["default"], f"{readme}: default of {row['name']}"


@pytest.mark.parametrize(
    "model, override, problem",
    [
        (MapParams, "waypoint_spacing=0", "waypoint_spacing"),
        (MapParams, "routing.lane_change_cost=-1", "routing.lane_change_cost"),
        (MapParams, "vehicle.max_speed=10", "vehicle"),
        (PredictionParams, "particles=1", "particles"),
        (PredictionParams, "restart_gap=0.5", "restart_gap"),
        (DeciderParams, "follow_heading=120", "follow_heading"),
        (DeciderParams, "vehicle.max_accel=0", "vehicle.max_accel"),
        (FsmParams, "vehicle.emergency_decel=2", "emergency_decel"),
        (FsmParams, "vehicle.no_such_capability=1", "vehicle.no_such_capability"),
        (SimParams, "bridge.step_length=0", "bridge.step_length"),
        (SimParams, "noise.mild.miss_probability=2", "noise.mild.miss_probability"),
        (SimParams, "vehicle.comfort_decel=-1", "vehicle.comfort_decel"),
    ],
)
def test_a_bad_value_is_rejected_with_the_parameter_named(model, override: str, problem: str) -> None:
    with pytest.raises(ParamsError, match=re.escape(problem)):
        load_params(model, None, [override])


def test_the_vehicle_gives_its_capabilities_to_every_field_that_reads_them() -> None:
    fast = ["vehicle.max_speed=13.89", "vehicle.max_accel=2.0", "vehicle.comfort_decel=3.0"]
    fsm = load_params(FsmParams, None, fast)
    decider = load_params(DeciderParams, None, fast)
    sim = load_params(SimParams, None, fast)
    assert fsm.cruise_speed == decider.ego_max_speed == 13.89
    assert fsm.max_accel == decider.ego_acceleration == 2.0
    assert fsm.max_decel == decider.comfort_deceleration == sim.bridge.stop_decel == sim.baselines.comfort_decel == 3.0
    # a service's own key still wins over the vehicle's
    assert load_params(FsmParams, None, [*fast, "cruise_speed=10"]).cruise_speed == 10.0


def test_a_users_file_is_merged_over_the_defaults(tmp_path: Path) -> None:
    user = tmp_path / "mine.yaml"
    user.write_text("clear_hold: 0.8\nvehicle:\n  max_speed: 12.0\n")
    fsm = load_params(FsmParams, user, ["stop_margin=1.5"])
    assert (fsm.clear_hold, fsm.cruise_speed, fsm.stop_margin) == (0.8, 12.0, 1.5)
    assert fsm.model_dump() == {**FsmParams().model_dump(), "clear_hold": 0.8, "cruise_speed": 12.0, "stop_margin": 1.5}
    sim = tmp_path / "sim.yaml"
    sim.write_text("noise:\n  mild:\n    range: 80.0\n  custom:\n    latency: 0.2\n")
    p = load_params(SimParams, sim)
    assert sorted(p.noise) == ["custom", "harsh", "mild", "none", "urban"]
    assert p.noise["mild"].range == 80.0 and p.noise["mild"].position_sigma == 0.3
    assert p.noise["custom"] == p.noise["none"].model_copy(update={"latency": 0.2})
