"""The closed loop's settings of the pipeline's services: closed_loop.yaml, loaded and checked.

Each service's entries become its ``--set KEY=VALUE`` flags (``ClosedLoop.flags``), given
after the service's own YAML: first ``vehicle.KEY=VALUE`` for ego's capabilities (to the
services that plan with them), then the service's own entries (and the decider the latency of
the noise profile's perception), then in lockstep its wall-clock watchdogs set to
``lockstep_watchdog``. Why each one differs from the default
is written in the YAML file. ``giveway eval``, ``giveway demo`` (giveway.sim.stack) and
``giveway up --episodes`` all start the services with these flags.
"""

from pathlib import Path
from typing import ClassVar, Literal

from pydantic import Field, StrictBool, StrictFloat, StrictInt, StrictStr, field_validator

from giveway.runtime.params import YamlParams, load_params, vehicle_fields
from giveway.runtime.vehicle import VehicleParams
from giveway.services.fsm.params import FsmParams
from giveway.services.prediction.params import PredictionParams
from giveway.services.yield_decider.params import DeciderParams

DEFAULT_PATH = Path(__file__).with_name("closed_loop.yaml")

Service = Literal["prediction", "decider", "fsm"]  # as giveway.sim.stack.SERVICES names them
Value = StrictBool | StrictInt | StrictFloat | StrictStr
# the parameter model of each service: the ones with vehicle fields get the vehicle section
MODELS: dict[str, type[YamlParams]] = {
    "prediction": PredictionParams,
    "decider": DeciderParams,
    "fsm": FsmParams,
}


class ClosedLoop(YamlParams):
    defaults_file: ClassVar[Path] = DEFAULT_PATH

    lockstep_watchdog: float = Field(
        gt=0.0,
        description="[s] the services' wall-clock silence watchdogs in lockstep (above the"
        " bridge's lockstep_timeout)",
    )
    vehicle: dict[str, Value] = Field(
        description="[-] ego's capabilities in the closed loop (keys of giveway/runtime/vehicle.yaml),"
        " given to every service that plans with them"
    )
    services: dict[Service, dict[str, Value]] = Field(
        description="[-] per service, parameter -> value, set in this order"
    )
    watchdogs: dict[Service, list[StrictStr]] = Field(
        description="[-] per service, its wall-clock silence watchdogs: set to lockstep_watchdog in lockstep only"
    )

    @field_validator("watchdogs")
    @classmethod
    def _known_watchdogs(cls, value: dict[str, list[str]]) -> dict[str, list[str]]:
        for service, names in value.items():
            unknown = sorted(set(names) - set(MODELS[service].model_fields))
            if unknown:
                raise ValueError(f"not a parameter of {service}: {', '.join(unknown)}")
        return value

    @field_validator("vehicle")
    @classmethod
    def _known_capabilities(cls, value: dict[str, Value]) -> dict[str, Value]:
        unknown = sorted(set(value) - set(VehicleParams.model_fields))
        if unknown:
            raise ValueError(f"not a capability of giveway/runtime/vehicle.yaml: {', '.join(unknown)}")
        return value

    def flags(self, *, lockstep: bool = True, perception_latency: float = 0.0) -> dict[str, tuple[str, ...]]:
        """Per service, its command-line arguments: ``--set KEY=VALUE`` for every entry (the
        watchdogs' only in ``lockstep``); the decider is told the latency [s] of the
        perception it gets (a noise profile's ``latency``) when it has one."""
        out = {}
        for service, model in MODELS.items():
            entries = [(f"vehicle.{k}", v) for k, v in self.vehicle.items()] if vehicle_fields(model) else []
            entries += list(self.services.get(service, {}).items())
            if service == "decider" and perception_latency > 0.0:
                entries.append(("perception_latency", perception_latency))
            if lockstep:
                entries += [(name, self.lockstep_watchdog) for name in self.watchdogs.get(service, [])]
            if entries:
                out[service] = tuple(arg for key, value in entries for arg in ("--set", f"{key}={value}"))
        return out


def load(path: str | Path | None = None) -> ClosedLoop:
    """closed_loop.yaml, or a file of the same layout at ``path``; a ParamsError names what is
    wrong in it."""
    return load_params(ClosedLoop, path)
