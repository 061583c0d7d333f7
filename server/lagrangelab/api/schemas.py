"""Request bodies, with bounds that reject bad input before it reaches the core."""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import AfterValidator, BaseModel, ConfigDict, Field
from pydantic_core import PydanticCustomError

from lagrangelab.classes.errors import ClassError
from lagrangelab.classes.roster import MAX_ATTEMPTS_LIMIT, MAX_NAME, MAX_TITLE, clean_text

ModelSpec = str | dict[str, Any]


class DeriveRequest(BaseModel):
    model_config = ConfigDict(extra="forbid")
    model: ModelSpec = Field(description="A built-in model id or a model in the model format.")
    detail: Literal["full", "outline"] = Field(
        default="full", description="full: every expression printed; outline: large expressions deferred "
        "(size, summary and the path to fetch each from POST /api/derive/part).")


class DerivePartRequest(BaseModel):
    model_config = ConfigDict(extra="forbid")
    model: ModelSpec = Field(description="A built-in model id or a model in the model format.")
    path: str = Field(max_length=300, description="A 'deferred' path of the outline, or steps/<id> for a whole step.")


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
    model: ModelSpec | None = Field(default=None, description="Required unless 'exercise' is given.")
    target: str | None = Field(default=None, max_length=64, description="e.g. 'mass_matrix:1,1', 'equation:2', 'christoffel:1,2,1'; required unless 'exercise' is given.")
    answer: str = Field(max_length=4000, description="The answer as an expression string.")
    exercise: str | None = Field(default=None, max_length=80, description="An exercise id of the course: the model and target are then the exercise's, and a joined student's attempt is recorded; the worked solution comes by the class's rule (joined) or after three wrong tries proven by 'tries_token'.")
    attempt: int | None = Field(default=None, ge=1, le=1_000_000, description="Accepted and ignored (it used to "
                                "count the browser's wrong answers; the server now counts them by 'tries_token').")
    tries_token: str | None = Field(default=None, max_length=512, description="The 'tries_token' of the previous "
                                    "answer to this exercise (a visitor who has not joined): the wrong tries so far, signed.")


class HintRequest(BaseModel):
    model_config = ConfigDict(extra="forbid")
    exercise: str = Field(max_length=80, description="An exercise id of the course.")
    tries_token: str | None = Field(default=None, max_length=512, description="The last 'tries_token' of a visitor who has not joined.")


# ---- classes ------------------------------------------------------------------------------------

def _text(field: str, limit: int) -> AfterValidator:
    """The class layer's rule for a name or a title (``too_large``, ``bad_shape``) as a validator."""

    def validate(value: str) -> str:
        try:
            return clean_text(value, field, limit)
        except ClassError as err:
            raise PydanticCustomError(err.code, err.message) from None

    return AfterValidator(validate)


StudentName = Annotated[str, _text("name", MAX_NAME)]
ClassTitle = Annotated[str, _text("title", MAX_TITLE)]
Count = Annotated[int, Field(strict=True, ge=0, le=MAX_ATTEMPTS_LIMIT)]


class StoredAnswer(BaseModel):
    """One entry of the browser's progress; anything but the answer (a "solved" flag) is ignored."""

    model_config = ConfigDict(extra="ignore")
    answer: str = Field(max_length=4000)


class JoinRequest(BaseModel):
    model_config = ConfigDict(extra="forbid")
    code: str = Field(max_length=64, description="The class's join code (any case; spaces and dashes ignored).")
    name: StudentName = Field(description=f"The name the instructor sees, at most {MAX_NAME} characters.")
    resume_key: str | None = Field(default=None, max_length=64, description="Given when joining: continues as that student.")
    student_number: str | None = Field(default=None, max_length=254, description="The student number (letters and "
                                       "digits) or e-mail address a class with a 'student_id_rule' asks for.")
    progress: dict[str, Annotated[dict[str, StoredAnswer], Field(max_length=200)]] | None = Field(
        default=None, max_length=200,
        description="The browser's progress {lesson slug: {exercise id: {answer}}}: each answer is re-checked.")


class LoginRequest(BaseModel):
    model_config = ConfigDict(extra="forbid")
    email: str = Field(max_length=320)
    password: str = Field(max_length=1024)


class NewClassRequest(BaseModel):
    model_config = ConfigDict(extra="forbid")
    title: ClassTitle


class ClassSettingsRequest(BaseModel):
    model_config = ConfigDict(extra="forbid")
    max_attempts: Annotated[int, Field(strict=True, ge=1, le=MAX_ATTEMPTS_LIMIT)] | None = Field(
        default=None, description="Attempts allowed per exercise; null: no limit.")
    hint_after: Count = Field(default=0, description="Hints are shown after this many attempts (0: at once).")
    solution_after: Count | None = Field(default=3, description="The worked solution is shown after this many "
                                         "recorded wrong attempts; null: only when the attempts run out.")
    join_open: bool = Field(default=True, strict=True, description="false: nobody new can join (the code is closed).")
    student_id_rule: Literal["number", "email"] | None = Field(
        default=None, description="What a student gives on joining besides a name: null, a student number, an e-mail.")
    archived: bool = Field(default=False, strict=True, description="true archives the class, false takes it back.")


class StudentEditRequest(BaseModel):
    model_config = ConfigDict(extra="forbid")
    name: StudentName | None = Field(default=None, description="A new name (the rules of joining; 409 name_taken).")
    student_number: str | None = Field(default=None, max_length=254, description="The student number or e-mail; null clears it.")


class MergeRequest(BaseModel):
    model_config = ConfigDict(extra="forbid")
    into: str = Field(max_length=16, description="The id of the original student, in the same class.")


class CoInstructorRequest(BaseModel):
    model_config = ConfigDict(extra="forbid")
    email: str = Field(max_length=320, description="The e-mail of an existing instructor account.")


class AssignmentRequest(BaseModel):
    model_config = ConfigDict(extra="forbid")
    due: str = Field(max_length=40, description="The due time as read on the zone's clock, e.g. 2027-01-15T23:59.")
    time_zone: str = Field(default="UTC", max_length=64, description="An IANA time zone, e.g. Europe/Berlin.")


class ConceptCheckRequest(BaseModel):
    model_config = ConfigDict(extra="forbid")
    id: str = Field(max_length=80, description="The concept check's id (unique across the course).")
    choice: int = Field(ge=0, le=64, description="The chosen option, 0-based in the order the lesson lists them "
                        "(for a true/false check 0 is true, 1 is false).")


# ---- identification -----------------------------------------------------------------------------

Row = Annotated[list[float], Field(max_length=64)]


class IdentifySamples(BaseModel):
    """Measured motions: N samples of each, every sample one number per coordinate (NaN and
    infinities pass validation so that the core names the offending sample)."""

    model_config = ConfigDict(extra="forbid")
    t: list[float] | None = Field(default=None, max_length=100_000, description="Sample times (accepted, not used).")
    q: list[Row] = Field(max_length=100_000)
    qdot: list[Row] = Field(max_length=100_000)
    qddot: list[Row] = Field(max_length=100_000)
    tau: list[Row] = Field(max_length=100_000, description="The generalized forces: M q̈ + C q̇ + g (+ friction).")


class FrictionColumns(BaseModel):
    model_config = ConfigDict(extra="forbid")
    viscous: bool = Field(default=False, description="Add a column q̇_i per joint (viscous coefficient F_v,i).")
    coulomb: bool = Field(default=False, description="Add a column sign(q̇_i) per joint (Coulomb coefficient F_c,i).")


class IdentifyRequest(BaseModel):
    model_config = ConfigDict(extra="forbid", json_schema_extra={"examples": [{
        "model": "pendulum", "samples": {"q": [[0.1], [0.5], [1.0], [-0.4], [0.8]], "qdot": [[0.0], [1.0], [-1.0], [0.5], [2.0]],
                                         "qddot": [[1.0], [0.0], [2.0], [-1.0], [0.5]],
                                         "tau": [[1.979], [4.803], [10.155], [-4.77], [7.737]]},
        "friction": {"viscous": True},
    }]})
    model: ModelSpec = Field(description="A built-in model id or a model in the model format.")
    params: dict[str, Annotated[float, Field(allow_inf_nan=False)]] | None = Field(
        default=None, description="Values of parameters that stay inside the regressor (known geometry); default the model's.")
    samples: IdentifySamples | None = Field(default=None, description="The samples as arrays; or give 'csv'.")
    csv: str | None = Field(default=None, max_length=5_000_000, description="The samples as CSV with columns <q>, "
                            "<q>_dot, <q>_ddot, tau_<q> per coordinate (the CSV of POST /api/inverse-dynamics).")
    friction: FrictionColumns | None = None
    rotor_inertia: bool = Field(default=False, description="Add a column q̈_i per joint (the rotor's inertia seen at the joint).")


class JointFriction(BaseModel):
    model_config = ConfigDict(extra="forbid")
    viscous: list[Annotated[float, Field(allow_inf_nan=False)]] | None = Field(default=None, max_length=64,
                                                                              description="F_v per joint (N·m·s/rad).")
    coulomb: list[Annotated[float, Field(allow_inf_nan=False)]] | None = Field(default=None, max_length=64,
                                                                              description="F_c per joint (N·m).")


class ExciteRequest(BaseModel):
    model_config = ConfigDict(extra="forbid", json_schema_extra={"examples": [{
        "model": "two_link_arm", "trajectory": ["0.9*sin(1.1*t) + 0.5*sin(2.7*t)", "1.1*sin(1.7*t) + 0.6*sin(3.3*t)"],
        "t_final": 10.0, "dt": 0.05, "noise": 0.05, "seed": 1, "friction": {"viscous": [0.3, 0.15]},
    }]})
    model: ModelSpec
    params: dict[str, Annotated[float, Field(allow_inf_nan=False)]] | None = Field(
        default=None, description="The true parameters of the simulated arm (default the model's).")
    trajectory: list[Annotated[str, Field(max_length=4000)] | Annotated[float, Field(allow_inf_nan=False)]] = Field(
        max_length=64, description="q*(t): one expression of t per coordinate (a sum of sines excites well).")
    t_final: Annotated[float, Field(gt=0, le=1e6, allow_inf_nan=False)]
    dt: Annotated[float, Field(gt=0, le=1e6, allow_inf_nan=False)]
    samples: Annotated[int, Field(ge=2, le=100_000)] | None = Field(default=None, description="The most samples, evenly spaced.")
    noise: Annotated[float, Field(ge=0, le=1e6, allow_inf_nan=False)] = Field(default=0.0, description="σ of the Gaussian noise added to τ.")
    seed: Annotated[int, Field(ge=0, le=2**32 - 1)] | None = Field(default=None, description="Seed of the noise (none: fresh noise).")
    friction: JointFriction | None = None
    rotor_inertia: list[Annotated[float, Field(allow_inf_nan=False)]] | None = Field(
        default=None, max_length=64, description="I_a per joint: the rotor's inertia seen at the joint (kg·m²).")


# ---- control ------------------------------------------------------------------------------------

_Row = Annotated[list[float], Field(max_length=128)]
Weight = float | _Row | Annotated[list[_Row], Field(max_length=128)]


class LqrRequest(BaseModel):
    """Body of ``POST /api/lqr``: LQR gains about an equilibrium at rest (q_eq, q̇ = 0, u_eq)."""

    model_config = ConfigDict(extra="forbid", json_schema_extra={"examples": [{
        "model": "cart_pole", "q_eq": [0, 0], "Q": [10, 10, 1, 1], "R": 1, "actuated": ["F"]}]})
    model: ModelSpec
    params: dict[str, float] | None = Field(default=None, description="Overrides of parameter defaults, by name.")
    q_eq: list[float] = Field(max_length=64, description="The equilibrium's coordinates (at rest).")
    u_eq: list[float] | None = Field(default=None, max_length=64, description="The inputs holding it there (default zeros), one per model input.")
    Q: Weight = Field(description="State weight on x = (q, q̇): a number (times I), the diagonal (2n numbers) or 2n rows; symmetric, ≥ 0.")
    R: Weight = Field(description="Input weight on the actuated inputs: a number, the diagonal or rows; symmetric, > 0.")
    actuated: list[str | int] | None = Field(default=None, max_length=64, description="The inputs LQR may use, by name or index "
                                             "(default all); the others stay at u_eq (the Acrobot: [\"tau2\"]).")
