"""The base of the lesson reader: where its problems go, the line of a key in a block's body,
a required key, and the model a block names (a built-in id or a file of lessons/models/).

The checks of each directive are mixins on this class (:mod:`.exercise_blocks`,
:mod:`.plot_blocks`, :mod:`.page_blocks`); :class:`~.reader.LessonReader` puts them together."""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

from lagrangelab.core.errors import ModelError
from lagrangelab.core.model.builtin import builtin_data
from lagrangelab.core.model.model import load_model
from lagrangelab.lessons.records import LessonError
from lagrangelab.lessons.spec import MODEL_FILE_RE, suggest


class BlockReader:
    """Reads one lesson file; every problem is appended to ``errors`` (never raised)."""

    def __init__(self, path: Path, rel: str, models: set[str]) -> None:
        self.path, self.rel, self.models = path, rel, models
        self.model_files: dict[str, dict[str, Any]] = {}  # model_file name → the model's data
        self.errors: list[LessonError] = []
        self.deferred: list[dict[str, Any]] = []
        self._body = ""
        self._fence = 0

    def error(self, line: int, message: str) -> None:
        self.errors.append(LessonError(self.rel, line, message))

    def check_model(self, line: int, model: object) -> bool:
        if not isinstance(model, str) or model not in self.models:
            self.error(line, f"Unknown model {model!r}{suggest(str(model), self.models)}; "
                             f"built-in models: {', '.join(sorted(self.models))}.")
            return False
        return True

    def at(self, key: str, fence: int) -> int:
        """The file line of ``key:`` in the current block's body (the fence line if absent)."""
        for j, text in enumerate(self._body.split("\n")):
            if re.match(rf"^{re.escape(key)}\s*:", text):
                return fence + 1 + j
        return fence

    def _need(self, data: dict[str, Any], key: str, line: int, kind: str, types: tuple = (str,)) -> Any:
        value = data.get(key)
        if value is None or not isinstance(value, types) or (isinstance(value, str) and not value.strip()):
            self.error(self.at(key, line), f"A '{kind}' block needs '{key}'.")
            return None
        return value

    def _model_of(self, data: dict[str, Any], line: int, kind: str) -> str | None:
        if kind in ("derive", "exercise") and "model_file" in data:
            if "model" in data:
                self.error(self.at("model_file", line), f"A '{kind}' block names its model by 'model' or by 'model_file', not both.")
            return self._model_file(data["model_file"], self.at("model_file", line))
        model = self._need(data, "model", line, kind)
        if model is not None and self.check_model(self.at("model", line), model):
            return model
        return None

    def _model_file(self, name: Any, line: int) -> str | None:
        """A model of lessons/models/ (validated like a posted one); its data goes into the block."""
        folder = self.path.parent / "models"
        if not isinstance(name, str) or not MODEL_FILE_RE.match(name):
            self.error(line, f"'model_file' must be the name of a .json file in {folder.name}/ next to the lessons, got {name!r}.")
            return None
        path = folder / name
        if not path.is_file():
            known = sorted(p.name for p in folder.glob("*.json")) if folder.is_dir() else []
            self.error(line, f"There is no model file '{name}' in the lessons' models/ folder{suggest(name, known)}.")
            return None
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
            load_model(data)
        except (OSError, ValueError) as err:  # JSONDecodeError and ModelError are ValueErrors
            where = f" (at {err.where})" if isinstance(err, ModelError) and err.where else ""
            self.error(line, f"The model file '{name}' is not a valid model: {getattr(err, 'message', err)}{where}.")
            return None
        self.model_files[name] = data
        return f"file:{name}"

    def _use_model(self, model: str | None, block: dict[str, Any]) -> Any:
        """The block's ``model`` for the page: a built-in id, or a model file's data (and its name)."""
        if model is not None and model.startswith("file:"):
            data = self.model_files[model[5:]]
            block["model"] = data
            block["model_name"] = str(data.get("name") or model[5:])
            return data
        return model

    def _item_line(self, list_line: int, index: int) -> int:
        """The file line of item ``index`` (0-based) of the YAML list that starts at ``list_line``."""
        lines = self._body.split("\n")
        start = list_line - self._fence - 1
        seen = -1
        for j in range(max(start, 0), len(lines)):
            if re.match(r"^\s*-\s", lines[j]) or re.match(r"^\s*-$", lines[j]):
                seen += 1
                if seen == index:
                    return self._fence + 1 + j
        return list_line

    def model_data(self, model: str) -> dict[str, Any]:
        """The data of a block's model: a model file's (``file:<name>``) or a built-in's."""
        return self.model_files[model[5:]] if model.startswith("file:") else builtin_data(model)
