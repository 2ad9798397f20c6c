"""Ego's capabilities, declared once (vehicle.yaml) for every service that plans with them."""

from pathlib import Path
from typing import ClassVar

from pydantic import Field, model_validator

from giveway.runtime.params import YamlParams

DEFAULT_PARAMS = Path(__file__).with_name("vehicle.yaml")


class VehicleParams(YamlParams):
    """The ``vehicle`` section: a service field made with ``vehicle_field(KEY)`` defaults to KEY."""

    defaults_file: ClassVar[Path] = DEFAULT_PARAMS

    max_speed: float = Field(
        gt=0.0, le=60.0, description="[m/s] the fastest ego drives where no lane limit is lower"
    )
    max_accel: float = Field(gt=0.0, le=5.0, description="[m/s²] ego's comfortable acceleration")
    comfort_decel: float = Field(
        gt=0.0,
        le=5.0,
        description="[m/s²] ego's comfortable braking: the limit of every stop but an emergency",
    )
    max_jerk: float = Field(
        gt=0.0, le=20.0, description="[m/s³] limit on how fast ego's commanded deceleration grows"
    )
    emergency_decel: float = Field(gt=0.0, le=12.0, description="[m/s²] ego's hard braking in an emergency")

    @model_validator(mode="after")
    def _consistent(self) -> "VehicleParams":
        if self.emergency_decel < self.comfort_decel:
            raise ValueError("emergency_decel must be at least comfort_decel")
        return self
