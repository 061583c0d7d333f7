"""What serves the core to users without being web code: the settings (``config.py``), the
service with its caches (``service.py``), the worker processes with their time and memory
limits (``workers.py``) and the one place the service is built (``composition.py``)."""
