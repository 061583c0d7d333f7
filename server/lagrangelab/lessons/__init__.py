"""The course: the lesson loader (Markdown with front matter and live blocks, checked with
file:line errors), in ``loader.py``."""

from lagrangelab.lessons.loader import *  # noqa: F403
from lagrangelab.lessons.loader import __all__  # noqa: F401
