"""The closed loop's settings of the pipeline's services: closed_loop.yaml, loaded and checked.

Each service's entries become its ``--set KEY=VALUE`` flags (``ClosedLoop.flags``), given
after the service's own YAML; why each one differs from the service's default is written
in the YAML file.
"""

from pathlib import Path
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, StrictBool, StrictFloat, StrictInt, StrictStr

from giveway.runtime.params import load_params

DEFAULT_PATH = Path(__file__).with_name("closed_loop.yaml")

Service = Literal["prediction", "decider", "fsm"]  # as giveway.sim.stack.SERVICES names them
Value = StrictBool | StrictInt | StrictFloat | StrictStr


class ClosedLoop(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")

    lockstep_watchdog: float = Field(
        gt=0.0,
        description="[s] the services' wall-clock silence watchdogs in lockstep (above the"
        " bridge's lockstep_timeout)",
    )
    services: dict[Service, dict[str, Value]] = Field(
        description="per service, parameter -> value, set in this order"
    )

    def flags(self) -> dict[str, tuple[str, ...]]:
        """Per service, its command-line arguments: ``--set KEY=VALUE`` for every entry."""
        return {
            service: tuple(arg for key, value in values.items() for arg in ("--set", f"{key}={value}"))
            for service, values in self.services.items()
        }


def load(path: str | Path = DEFAULT_PATH) -> ClosedLoop:
    """closed_loop.yaml (or ``path``); a ParamsError names what is wrong in it."""
    return load_params(ClosedLoop, path)
