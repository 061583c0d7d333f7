"""The thin HTTP layer: FastAPI routes over the core and the service caches."""
