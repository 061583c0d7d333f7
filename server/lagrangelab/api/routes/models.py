"""GET /api/models, GET /api/models/{id} and POST /api/models/import (URDF)."""

from typing import Literal

from fastapi import APIRouter
from fastapi.concurrency import run_in_threadpool
from pydantic import BaseModel, ConfigDict, Field

from lagrangelab.api.deps import ServiceDep
from lagrangelab.api.one_hop import OneHopRoute
from lagrangelab.core.model.urdf import MAX_BYTES, read_urdf

router = APIRouter(prefix="/api", tags=["models"], route_class=OneHopRoute)


class ImportRequest(BaseModel):
    """Body of ``POST /api/models/import``."""

    model_config = ConfigDict(extra="forbid")
    format: Literal["urdf"] = "urdf"
    source: str = Field(max_length=MAX_BYTES, description="The robot description (URDF XML text).")
    parameters: Literal["symbolic", "numeric"] = Field(
        default="symbolic", description="'symbolic': each mass, inertia entry and joint offset a named parameter "
                                        "(default the file's number); 'numeric': the file's numbers in the model.")
    snap: bool = Field(default=True, description="Make angles within 1e-4 of a quarter turn exact multiples of pi/2 "
                                                 "(each change listed in 'snapped'); false keeps the file's numbers as written.")
    wheels: Literal["free", "no_slip"] | None = Field(
        default=None, description="A robot on a planar base joint (a floating planar body): 'free' (the default) drives it "
                                  "by F_x, F_y, M_z; 'no_slip' adds the wheels' no-slip constraints and their torques. "
                                  "Only for a URDF with a planar joint.")


@router.post("/models/import")
async def create_import(body: ImportRequest, service: ServiceDep) -> dict:
    """A robot description as a kinematic-tree model, ready for every other endpoint; the model is
    validated (loaded) before it is returned, so what comes back derives."""
    out = await run_in_threadpool(read_urdf, body.source, body.parameters, "-z", body.snap, body.wheels)
    await run_in_threadpool(service.load, out.model)
    answer = {"model": out.model, "warnings": out.warnings, "snapped": out.snapped,
              "dropped": [d.as_json() for d in out.dropped]}
    return answer | ({"planar_base": out.planar_base} if out.planar_base is not None else {})


@router.get("/models")
def read_models(service: ServiceDep) -> list[dict]:
    """The built-in models: id, title, summary, coordinates, parameter defaults and whether the
    workbench opens with it."""
    return service.list_models()


@router.get("/models/{model_id}")
def read_model(model_id: str, service: ServiceDep) -> dict:
    """A built-in model in the model format (post it back, changed, as a custom model)."""
    _, model = service.load(model_id)
    return model.to_dict()
