"""GET /api/models and GET /api/models/{id}."""

from fastapi import APIRouter

from lagrangelab.api.deps import ServiceDep

router = APIRouter(prefix="/api", tags=["models"])


@router.get("/models")
def read_models(service: ServiceDep) -> list[dict]:
    """The built-in models: id, title, summary, coordinates and parameter defaults."""
    return service.list_models()


@router.get("/models/{model_id}")
def read_model(model_id: str, service: ServiceDep) -> dict:
    """A built-in model in the model format (post it back, changed, as a custom model)."""
    _, model = service.load(model_id)
    return model.to_dict()
