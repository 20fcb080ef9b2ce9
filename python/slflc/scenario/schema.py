"""Scenario files: one validated description of a flight (vehicle, controller gains, trajectory,
sensors, disturbances) that simulation, studies and the flight runtime all read.

A scenario is TOML. Every key is checked: an unknown key, a wrong type or a value outside its
range gives a one-line error naming the field (``ScenarioError``; the CLI exits with code 2).
The defaults are the paper's: Table 1's vehicle and the gains of eqs. 45-50.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path
from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, create_model, field_validator, model_validator
from pydantic_core import PydanticCustomError

from slflc import _core
from slflc.core.parameters import schema_fields

from slflc.core.errors import InputError
from slflc.core.laws import LAW_LABELS, LAWS

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

#: the simulated airframes, as the core declares them (slflc/sim/tricopter.hpp)
AIRFRAMES = tuple(_core.airframes)

# strict: a number must be a TOML number (not "2.0" or true)
NonNegative = Annotated[float, Field(ge=0, allow_inf_nan=False, strict=True)]
Finite = Annotated[float, Field(allow_inf_nan=False, strict=True)]
Triple = tuple[Finite, Finite, Finite]


class ScenarioError(InputError):
    """An invalid scenario: the message is one line that names the field."""


class Section(BaseModel):
    model_config = ConfigDict(extra="forbid", validate_assignment=True)


def _declared(name: str, doc: str, *structs: str, validators=None, **extra) -> type[Section]:
    """A scenario section whose keys are the core's declared parameters of ``structs``."""
    fields = {**schema_fields(*structs), **extra}
    return create_model(name, __base__=Section, __doc__=doc, __validators__=validators, **fields)


def airframe_preset(airframe: str) -> dict:
    """The [vehicle] keys of an airframe's preset (the core's ``airframe_preset``)."""
    preset = _core.airframe_preset(getattr(_core.Airframe, airframe))
    keys = {}
    for p in _core.parameter_tables()["TricopterParams"]["parameters"]:
        value = getattr(preset, p["name"])
        value = tuple(value) if p["kind"] == "vector" else value
        if not (isinstance(value, float) and math.isnan(value)):  # NaN: unset, as declared
            keys[p["name"]] = value
    return keys


def _preset_defaults(self):
    """The keys a [vehicle] table leaves out take its airframe's preset (Table 1's for the
    tricopter: the declared defaults). The keys it gives stay its own (``model_fields_set``)."""
    if self.airframe != "tricopter":
        for key, value in airframe_preset(self.airframe).items():
            if key not in self.model_fields_set:
                self.__dict__[key] = value  # a preset value, in range by construction
    return self


def vehicle_with_airframe(vehicle, airframe: str) -> dict:
    """The [vehicle] table of the Vehicle section ``vehicle`` moved to ``airframe``: the keys the
    scenario gave carry over, the others take the new airframe's preset."""
    return {**vehicle.model_dump(exclude_unset=True), "airframe": airframe}


Vehicle = _declared(
    "Vehicle", "The simulated vehicle (default: Table 1's tricopter) and its trim errors; "
    "`airframe` picks a preset whose values fill the keys the table leaves out.",
    "TricopterParams", "VehicleErrors",
    validators={"preset_defaults": model_validator(mode="after")(_preset_defaults)},
    airframe=(Literal[AIRFRAMES], "tricopter"))


Controller = _declared(
    "Controller", "Gains of the three axes (x, y, z) for every law and the outer loop's limits; "
    "the paper's eqs. 45-52 by default.", "ControllerSettings")
Trajectory = _declared(
    "Trajectory", "The reference: a shape and its size, period and ramp.", "TrajectoryParams",
    kind=(Literal[tuple(_core.TrajectoryKind.__members__)], "figure_eight"))
Sensors = _declared(
    "Sensors", "Motion capture, rate gyro and the set-point filter.", "MotionCaptureParams",
    "ReferenceFilterParams")


Unmodelled = _declared(
    "Unmodelled", "What the idealised vehicle leaves out (all off by default): set-point delay "
    "and jitter, attitude-loop lag and delay, vibration, motion-capture dropouts, thrust loss and "
    "rotor mismatch.", "UnmodelledDynamics")

#: the [unmodelled] presets a scenario picks with ``vehicle_model``; "calibrated" is the set
#: `slflc calibrate` fitted to the paper's FLC flights (vehicle_models/calibrated.toml)
VEHICLE_MODELS = ("ideal", "calibrated")


def vehicle_model_preset(name: str) -> dict:
    """The [unmodelled] keys of a vehicle model: none for "ideal", the fitted ones otherwise."""
    if name == "ideal":
        return {}
    path = Path(__file__).parent / "vehicle_models" / f"{name}.toml"
    return tomllib.loads(path.read_text(encoding="utf-8")).get("unmodelled", {})


class PayloadDrops(Section):
    """Mass steps: step i releases masses[i] kg at times[i] s (a negative mass is a pick-up); the
    core refuses steps that take the vehicle to its empty mass or beyond the heaviest vehicle."""

    times: list[NonNegative] = []
    masses: list[Finite] = []

    @field_validator("masses")
    @classmethod
    def _same_length(cls, masses, info):
        times = info.data.get("times", [])
        if len(masses) != len(times):
            raise ValueError(f"must have as many entries as times ({len(times)})")
        return masses


GroundEffect = _declared("GroundEffect", "Cheeseman-Bennett ground effect (Case II).",
                         "GroundEffectParams")
Fan = _declared("Fan", "One fan's jet (Case III).", "FanParams")
Wind = _declared("Wind", "Fans and the turbulence they carry.", "TurbulenceParams",
                 fans=(list[Fan], []))


class Disturbances(Section):
    payload_drops: PayloadDrops = PayloadDrops()
    ground_effect: GroundEffect = GroundEffect()
    wind: Wind = Wind()


class FlightRuntime(Section):
    """How ``slflc fly`` flies this scenario on a real (or MAVLink-simulated) vehicle."""

    rate_hz: float = Field(100.0, strict=True, allow_inf_nan=False, ge=10, le=500, description="set-point rate")
    hover_thrust: float = Field(0.5, strict=True, allow_inf_nan=False, gt=0.05, lt=0.95, description="normalised thrust at m g (PX4 MPC_THR_HOVER)")
    estimate_timeout: float = Field(0.2, strict=True, allow_inf_nan=False, gt=0.01, le=2.0, description="s without a fresh estimate before the failsafe")
    failsafe: Literal["hold", "land"] = "hold"
    geofence_min: Triple = (-5.0, -5.0, -0.3)
    geofence_max: Triple = (5.0, 5.0, 5.0)
    max_speed: float = Field(10.0, strict=True, allow_inf_nan=False, gt=0, le=50, description="m/s; faster estimates are implausible")
    anchor: Literal["current", "absolute"] = Field(
        "current", description="start the trajectory where the vehicle is, or fly its absolute coordinates")

    @field_validator("geofence_max")
    @classmethod
    def _box(cls, hi, info):
        lo = info.data.get("geofence_min")
        if lo is not None and any(h <= l for h, l in zip(hi, lo)):
            raise ValueError("must exceed geofence_min on every axis")
        return hi


class ScenarioBase(Section):
    name: str = "flight"
    description: str = ""
    seed: int = Field(1, ge=0, lt=2**63, strict=True)
    controllers: list[Literal[LAWS]] = list(LAWS)  # type: ignore[valid-type]
    vehicle_model: Literal[VEHICLE_MODELS] = "ideal"  # type: ignore[valid-type]
    vehicle: Vehicle = Vehicle()
    unmodelled: Unmodelled = Unmodelled()
    controller: Controller = Controller()
    trajectory: Trajectory = Trajectory()
    sensors: Sensors = Sensors()
    disturbances: Disturbances = Disturbances()
    flight: FlightRuntime = FlightRuntime()

    @model_validator(mode="after")
    def _vehicle_model_preset(self):
        """The [unmodelled] keys the scenario leaves out take its vehicle model's values (the
        idealised vehicle's defaults for "ideal"); the keys it gives stay its own, and only they
        count as set (``model_dump(exclude_unset=True)`` writes them alone, so that a dump
        re-read under another vehicle model takes that model's values). A scenario that names a
        preset and sets every one of its keys to another value flies none of it (a full
        ``model_dump()`` of another vehicle, say): it is refused, naming ``vehicle_model``."""
        preset = vehicle_model_preset(self.vehicle_model)
        given = self.unmodelled.model_dump(include=self.unmodelled.model_fields_set)
        if preset and all(k in given and given[k] != v for k, v in preset.items()):
            raise PydanticCustomError(
                "preset_not_flown",
                "\"{name}\" flies none of its preset: [unmodelled] sets every one of its keys "
                "({keys}) to another value; leave them out, or say vehicle_model = \"ideal\"",
                {"key": "vehicle_model", "name": self.vehicle_model, "keys": ", ".join(preset)})
        unmodelled = Unmodelled.model_validate({**preset, **given})
        object.__setattr__(unmodelled, "__pydantic_fields_set__", set(given))
        self.__dict__["unmodelled"] = unmodelled
        return self

    @field_validator("controllers")
    @classmethod
    def _some(cls, v):
        if not v:
            raise ValueError("must name at least one of " + ", ".join(LAWS))
        return v


Scenario = create_model(
    "Scenario", __base__=ScenarioBase, __doc__="One flight: the vehicle, its controller, the "
    "trajectory, sensors, disturbances and the runtime's settings.", **schema_fields("FlightConfig"))


