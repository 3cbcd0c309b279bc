"""What ``robustgait validate`` is asked to do: a validated, frozen request with its rules.

The request says which plant runs which controllers on which scenario, in which mode:

``single``
    one run per controller;
``sweep``
    the largest survivable push per controller and axis (template only);
``trials``
    a paired campaign of ``trials`` seeds from ``seed`` per controller, on an executor (a local
    process pool of ``workers``, a Dask ``scheduler``, or a ``cluster = 'local'``), optionally
    ``calibrate``d first.

An option that would do nothing is refused with one line that names what applies instead
(:class:`ValidateError`): the campaign options outside a campaign, ``workers`` with a sweep,
the A1's options (model, video, viewer, payload, terrain, ``mpc.position_reference =
'touchdown'``) on the template, the scenario's own
``seed`` in a campaign (a campaign's seeds are ``seed, seed + 1, ...``; one seed concept). The
rules that need the spec (the scenario's kind, payload and terrain) are in :meth:`check`.
Only the options the user set (``model_fields_set``) are refused, so defaults never are.
"""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from robustgait.errors import UserError
from robustgait.spec import GaitSpec, Scenario
from robustgait.validation.laws import ALL, CONTROLLERS
from robustgait.validation.runner import magnitude_field
from robustgait.validation.trial import check_plant_reference

__all__ = ["OPTION", "ValidateError", "ValidateRequest", "make_request"]


class ValidateError(UserError, ValueError):
    """A validation request that cannot run; the message names the fix."""


#: The command-line option of each request field (what a refusal names).
OPTION: dict[str, str] = {
    "plant": "--plant",
    "mode": "--sweep/--trials",
    "scenario": "--scenario",
    "controllers": "--controller",
    "seed": "--seed",
    "trials": "--trials",
    "workers": "--workers",
    "scheduler": "--scheduler",
    "cluster": "--cluster",
    "calibrate": "--calibrate",
    "calibrate_trials": "--calibrate-trials",
    "model_path": "--model",
    "video": "--video",
    "video_size": "--video-size",
    "viewer": "--viewer",
}
#: The one-line reason of a count below its minimum.
AT_LEAST: dict[str, str] = {
    "trials": "need at least one trial per controller",
    "workers": "need at least one worker",
    "calibrate_trials": "need at least one trial per calibration magnitude",
    "seed": "seeds are non-negative",
}
#: Options that only a campaign (``--trials``) reads.
CAMPAIGN_ONLY = ("seed", "calibrate", "calibrate_trials", "workers", "scheduler", "cluster")
#: The largest --video-size (4K UHD).
MAX_VIDEO_SIZE = (3840, 2160)
#: Options that only the full-order robot reads.
A1_ONLY = ("model_path", "video", "video_size", "viewer")


class ValidateRequest(BaseModel):
    """One ``validate`` invocation (module docstring); build it with :func:`make_request`."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    plant: Literal["srb", "a1"] = Field(
        "srb", description="srb (the template) or mujoco (the full-order robot of [model]; "
        "'a1' is its first name and the key campaigns keep)"
    )  # fmt: skip
    mode: Literal["single", "sweep", "trials"] = "single"
    scenario: str
    controllers: tuple[str, ...] = ALL
    seed: int = Field(0, ge=0, description="first seed of a campaign")
    trials: int | None = Field(None, ge=1, description="paired seeds per controller")
    workers: int | None = Field(None, ge=1, description="campaign processes (None: all cores)")
    scheduler: str | None = Field(None, description="a Dask scheduler: tcp://HOST:PORT")
    cluster: Literal["local"] | None = Field(None, description="'local': a Dask LocalCluster")
    calibrate: bool = False
    calibrate_trials: int = Field(10, ge=1, description="seeds per calibration magnitude")
    model_path: str | None = Field(None, description="another quadruped MJCF (overrides [model])")
    command: str = Field("", description="the command line as typed (kept in the artifact)")
    video: str | None = Field(None, description="an mp4 per controller (single A1 runs)")
    video_size: str | None = Field(
        None, pattern=r"^[1-9][0-9]*x[1-9][0-9]*$", description="WIDTHxHEIGHT of the video (px)"
    )
    viewer: bool = False

    @field_validator("plant", mode="before")
    @classmethod
    def _plant_alias(cls, v: object) -> object:
        return "a1" if v == "mujoco" else v

    @model_validator(mode="after")
    def _rules(self) -> ValidateRequest:
        given = self.model_fields_set
        unknown = [c for c in self.controllers if c not in CONTROLLERS]
        if not self.controllers or unknown:
            raise ValueError(
                f"--controller {','.join(self.controllers)}: choose {', '.join(CONTROLLERS)} "
                "or all"
            )
        if (self.mode == "trials") != (self.trials is not None):
            raise ValueError("--trials N is a campaign: mode 'trials' and N go together")
        if self.mode == "sweep" and "workers" in given:
            raise ValueError("--workers sets a campaign's processes; a sweep uses every core: "
                             "drop --workers")  # fmt: skip
        for f in CAMPAIGN_ONLY:
            if f in given and self.mode != "trials":
                raise ValueError(f"{OPTION[f]} applies to a campaign only: add --trials N or "
                                 f"drop {OPTION[f]}")  # fmt: skip
        if self.scheduler is not None and self.cluster is not None:
            raise ValueError("--scheduler and --cluster exclude each other: pick one")
        if "calibrate_trials" in given and not self.calibrate:
            raise ValueError("--calibrate-trials sets the calibration's seeds: add --calibrate")
        if self.calibrate and "normal" not in self.controllers:
            raise ValueError("--calibrate sets the difficulty for the normal MPC: include it")
        if self.video_size is not None:
            if self.video is None:
                raise ValueError("--video-size sets the frames of --video: add --video FILE.mp4")
            w, h = self.frame_size
            if w % 2 or h % 2 or w > MAX_VIDEO_SIZE[0] or h > MAX_VIDEO_SIZE[1]:
                raise ValueError(
                    f"--video-size {self.video_size}: width and height must be even (H.264) "
                    f"and at most {MAX_VIDEO_SIZE[0]}x{MAX_VIDEO_SIZE[1]}, e.g. 1280x720"
                )
        if self.mode == "trials" and (self.video is not None or self.viewer):
            raise ValueError("--video and --viewer show one run: drop --trials to use them")
        if self.plant == "srb":
            if self.video is not None or self.viewer:
                raise ValueError("--video and --viewer render the MuJoCo robot: use --plant a1")
            if self.model_path is not None:
                raise ValueError("--model is a MuJoCo robot: use it with --plant mujoco")
        if self.plant == "a1" and self.mode == "sweep":
            raise ValueError("margin sweeps run on the template: use --plant srb")
        return self

    @property
    def frame_size(self) -> tuple[int, int] | None:
        """``video_size`` as (width, height) pixels; None for the default size."""
        if self.video_size is None:
            return None
        w, h = self.video_size.split("x")
        return int(w), int(h)

    @property
    def campaign(self) -> bool:
        return self.mode == "trials"

    def check(self, spec: GaitSpec) -> Scenario:
        """The rules that need the spec; returns the scenario. ValidateError / SpecError."""
        check_plant_reference(spec, self.plant)
        sc = spec.scenario(self.scenario)
        name = self.scenario
        if self.mode == "sweep" and sc.kind != "push":
            raise ValidateError(f"--sweep peak needs a push scenario; '{name}' is a {sc.kind}")
        if self.plant == "srb" and sc.terrain:
            raise ValidateError(f"'{name}' has block terrain, which only the A1 has: "
                                "use --plant a1")  # fmt: skip
        if self.plant == "srb" and sc.payload_kg > 0:
            raise ValidateError(
                f"'{name}' carries payload_kg = {sc.payload_kg:g}, which only the A1 has: use "
                "--plant a1, or a scenario without payload on the template"
            )
        if self.campaign:
            try:
                magnitude_field(sc)
            except ValueError as exc:
                raise ValidateError(f"--trials with '{name}': {exc}") from None
            default_seed = type(sc).model_fields["seed"].default
            if "seed" in sc.model_fields_set and sc.seed != default_seed:
                raise ValidateError(
                    f"scenarios.{name}.seed = {sc.seed}: a campaign runs seeds --seed, --seed + "
                    f"1, ...: pass --seed {sc.seed} and remove the scenario's seed"
                )
        return sc


def make_request(**fields: object) -> ValidateRequest:
    """:class:`ValidateRequest` from the options given (None: not given); one-line errors."""
    given = {k: v for k, v in fields.items() if v is not None}
    try:
        return ValidateRequest.model_validate(given)
    except ValidationError as err:
        e = err.errors()[0]
        msg = e["msg"].removeprefix("Value error, ")
        if e["loc"]:
            field = str(e["loc"][0])
            msg = AT_LEAST.get(field, msg) if e["type"] == "greater_than_equal" else msg
            if e["type"] == "string_pattern_mismatch" and field == "video_size":
                msg = "give WIDTHxHEIGHT in pixels, e.g. 1280x720"
            raise ValidateError(f"{OPTION.get(field, field)} {e.get('input')}: {msg}") from None
        raise ValidateError(msg) from None
