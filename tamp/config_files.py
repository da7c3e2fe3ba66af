"""Reading the YAML files users write (scenes, robots): UTF-8 text, one YAML document, a
mapping of fields; pydantic's first error as one `SceneError` naming the file, the field and
the rule."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from tamp.errors import SceneError


class StrictModel(BaseModel):
    """Unknown keys rejected, numbers finite, values frozen."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


PositiveFloat = Annotated[float, Field(gt=0)]


def read_yaml(path: Path) -> Any:
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise SceneError(path, "(file)", "does not exist") from None
    except OSError as exc:
        raise SceneError(path, "(file)", f"cannot be read: {exc.strerror}") from None
    except UnicodeDecodeError as exc:
        raise SceneError(path, "(file)", f"is not UTF-8 text (byte {exc.start}): a YAML file is text") from None
    return parse_yaml(text, path)


def require_mapping(data: Any, source: Path) -> None:
    if data is None:
        raise SceneError(source, "(document)", "is empty: a mapping of fields is expected")
    if not isinstance(data, dict):
        raise SceneError(source, "(document)", f"must be a mapping of fields, not a {type(data).__name__}")


def parse_yaml(text: str, source: str | Path) -> Any:
    """A YAML document; SceneError naming `source` and the line when it is not YAML."""
    try:
        return yaml.safe_load(text)
    except RecursionError:
        raise SceneError(source, "(document)", "nests deeper than a scene or robot file can") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}" if mark is not None else "(file)"
        raise SceneError(source, where, f"is not valid YAML: {getattr(exc, 'problem', exc)}") from None


_SHAPE_TAGS = {"cylinder", "box", "prism"}


def scene_error_from_pydantic(path: Path, exc: ValidationError) -> SceneError:
    err = exc.errors()[0]
    parts: list[str] = []
    for item in err["loc"]:
        if isinstance(item, int):
            parts.append(f"[{item}]")
        elif item in _SHAPE_TAGS and parts and parts[-1].endswith("shape"):
            continue  # pydantic names the union member; the file does not
        else:
            parts.append(("." if parts else "") + str(item))
    field = "".join(parts) or "(top level)"
    kind = err["type"]
    if kind == "extra_forbidden":
        rule = "is not a known key"
    elif kind == "missing":
        rule = "is required"
    elif kind == "finite_number":
        rule = "must be a finite number"
    else:
        rule = err["msg"].removeprefix("Value error, ")
    return SceneError(path, field, rule)
