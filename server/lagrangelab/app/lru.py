"""The service's bounded LRU mapping: :class:`lagrangelab.core.lru.LRU` (kept in the core, which
caches with it too; imported from here by the service's modules)."""

from __future__ import annotations

from lagrangelab.core.lru import LRU

__all__ = ["LRU"]
