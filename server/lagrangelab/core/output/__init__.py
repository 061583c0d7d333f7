"""The derivation as the contract's JSON (``serialize.py``) and as LaTeX or Python downloads
(``export.py``)."""
