"""Request bodies, with bounds that reject bad input before it reaches the core."""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel, ConfigDict, Field

ModelSpec = str | dict[str, Any]


class DeriveRequest(BaseModel):
    model_config = ConfigDict(extra="forbid")
    model: ModelSpec = Field(description="A built-in model id or a model in the model format.")


class EvaluateRequest(BaseModel):
    model_config = ConfigDict(extra="forbid")
    model: ModelSpec
    params: dict[str, float] | None = Field(default=None, description="Overrides of parameter defaults, by name.")
    q: list[float] = Field(max_length=64, description="Coordinates, indexed like the model's coordinates.")
    qdot: list[float] = Field(max_length=64)
    qddot: list[float] | None = Field(default=None, max_length=64)
    tau: list[float] | None = Field(default=None, max_length=64)
    inputs: list[float] | None = Field(default=None, max_length=64, description="Input values when the inputs act through forces.")
    t: float = 0.0


class CheckRequest(BaseModel):
    model_config = ConfigDict(extra="forbid")
    model: ModelSpec
    target: str = Field(max_length=64, description="e.g. 'mass_matrix:1,1', 'equation:2', 'christoffel:1,2,1'.")
    answer: str = Field(max_length=4000, description="The answer as an expression string.")
    exercise: str | None = Field(default=None, max_length=80, description="The lesson exercise's id, to receive its "
                                 "worked solution once `attempt` says this browser has sent three wrong answers.")
    attempt: int | None = Field(default=None, ge=1, le=1_000_000, description="1 + the number of wrong answers this "
                                "browser already sent for `exercise`. A study aid, not an exam guard: nothing stops a "
                                "client from sending 3 at once.")


class ConceptCheckRequest(BaseModel):
    model_config = ConfigDict(extra="forbid")
    id: str = Field(max_length=80, description="The concept check's id (unique across the course).")
    choice: int = Field(ge=0, le=64, description="The chosen option, 0-based in the order the lesson lists them "
                        "(for a true/false check 0 is true, 1 is false).")
