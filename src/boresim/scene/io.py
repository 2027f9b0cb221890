"""Scene files: load and save (TOML, JSON), ``--set`` overrides, validation errors as
``(path, value, reason)`` problems, the scene hash and image scaling."""

from __future__ import annotations

import hashlib
import json
import re
import tomllib
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

from pydantic import (
    ValidationError,
)

from boresim.scene.base import (
    MISSING,
    SceneError,
)
from boresim.scene.root import Scene

# --------------------------------------------------------------------------- I/O


def _format_loc(loc: Iterable[Any]) -> str:
    # Discriminated unions add the tag to the path ("part.calibration_cylinder.length_mm");
    # drop it so the path is the one a user writes.
    parts = [str(p) for p in loc]
    tags = {
        "calibration_cylinder",
        "rifled_bore",
        "stepped",
        "array",
        "pit",
        "scratch",
        "crack",
        "checkerboard",
        "step_target",
    }
    return ".".join(p for p in parts if p not in tags)


def _problems(err: ValidationError) -> list[tuple[str, Any, str]]:
    out = []
    for e in err.errors(include_url=False):
        path = _format_loc(e["loc"])
        ctx = e.get("ctx") or {}
        if e["type"] == "scene_field":
            path = f"{path}.{ctx['field']}" if path else ctx["field"]
            out.append((path, ctx["value"], ctx["reason"]))
        elif e["type"] == "extra_forbidden":
            out.append((path, MISSING, "unknown key"))
        elif e["type"] == "missing":
            out.append((path, MISSING, "required field is missing"))
        else:
            msg = e["msg"].removeprefix("Value error, ")
            out.append((path, e.get("input", MISSING), msg))
    return out


def scene_from_dict(data: dict[str, Any], source: str = "") -> Scene:
    """Validate a plain dict into a :class:`Scene`, raising :class:`SceneError`."""
    try:
        return Scene.model_validate(data)
    except ValidationError as err:
        raise SceneError(_problems(err), source) from None


def scene_to_dict(scene: Scene) -> dict[str, Any]:
    """Plain JSON-able dict; ``None`` fields are left out (TOML has no null)."""
    return scene.model_dump(mode="json", exclude_none=True)


_TOML_ARRAY = re.compile(r"= \[\n((?:    [^\[\]{}\n]+,\n)+)\]")


def dumps_toml(scene: Scene) -> str:
    """TOML for people: arrays of plain values stay on one line (``image_size = [1392, 1040]``)."""
    import tomli_w

    text = tomli_w.dumps(scene_to_dict(scene))
    return _TOML_ARRAY.sub(
        lambda m: "= [" + ", ".join(v.strip().rstrip(",") for v in m.group(1).splitlines()) + "]",
        text,
    )


def dumps_json(scene: Scene) -> str:
    return json.dumps(scene_to_dict(scene), indent=2, sort_keys=True)


def _with_overrides(data: dict[str, Any], overrides: Sequence[str], source: str) -> Scene:
    """Apply ``--set`` overrides and validate. A value parsed as TOML that lands on a string
    field (``--set camera.name=2024``) is taken as the text the user typed."""
    d = apply_overrides(data, overrides)
    try:
        return Scene.model_validate(d)
    except ValidationError as err:
        raw = {k.strip(): v for k, _, v in (o.partition("=") for o in overrides)}
        retry = [
            path
            for e in err.errors(include_url=False)
            if e["type"] == "string_type" and (path := _format_loc(e["loc"])) in raw
        ]
        if not retry:
            raise SceneError(_problems(err), source) from None
        d = apply_overrides(d, [f"{p}={json.dumps(raw[p])}" for p in retry])
        return scene_from_dict(d, source)


def loads_toml(text: str, overrides: Sequence[str] = (), source: str = "") -> Scene:
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise SceneError([("(file)", MISSING, f"not valid TOML: {err}")], source) from None
    except RecursionError:
        problem = ("(file)", MISSING, "nested too deeply to be a scene")
        raise SceneError([problem], source) from None
    return _with_overrides(data, overrides, source)


def load_scene(path: str | Path, overrides: Sequence[str] = ()) -> Scene:
    """Load a scene from ``.toml`` or ``.json``, apply ``--set`` overrides, validate."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as err:
        raise SceneError([("(file)", str(path), err.strerror or str(err))]) from None
    except UnicodeDecodeError as err:
        raise SceneError([("(file)", str(path), f"not UTF-8 text ({err.reason})")]) from None
    if path.suffix == ".json":
        try:
            data = json.loads(text)
        except json.JSONDecodeError as err:
            raise SceneError([("(file)", MISSING, f"not valid JSON: {err}")], str(path)) from None
        if not isinstance(data, dict):
            raise SceneError([("(file)", MISSING, "a scene is a JSON object")], str(path))
        return _with_overrides(data, overrides, str(path))
    return loads_toml(text, overrides, str(path))


def save_scene(scene: Scene, path: str | Path) -> None:
    """Write a scene as TOML or JSON (by suffix), atomically."""
    path = Path(path)
    text = dumps_json(scene) if path.suffix == ".json" else dumps_toml(scene)
    from boresim.atomic import atomic_write_bytes

    atomic_write_bytes(path, text.encode())


def _parse_value(text: str) -> Any:
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text  # a bare word is a string: --set camera.name=Basler


def apply_overrides(data: dict[str, Any], overrides: Sequence[str]) -> dict[str, Any]:
    """Apply ``path.to.field=value`` overrides (values parsed as TOML) to a scene dict.

    List items are addressed by index (``part.sections.0.depth_mm=2``). Missing tables are
    created, so ``--set laser.power_mw=100`` adds a laser with defaults otherwise.
    """
    data = json.loads(json.dumps(data))  # deep copy; TOML data is JSON-compatible
    for ov in overrides:
        key, sep, raw = ov.partition("=")
        key = key.strip()
        if not sep or not key:
            raise SceneError([(ov, MISSING, "an override reads path.to.field=value")])
        node: Any = data
        parts = key.split(".")
        for i, p in enumerate(parts):
            last = i == len(parts) - 1
            if isinstance(node, list):
                if not p.isdigit() or int(p) >= len(node):
                    where = ".".join(parts[: i + 1])
                    raise SceneError([(where, MISSING, f"no item {p} (list of {len(node)})")])
                if last:
                    node[int(p)] = _parse_value(raw)
                else:
                    node = node[int(p)]
            elif isinstance(node, dict):
                if last:
                    node[p] = _parse_value(raw)
                else:
                    node = node.setdefault(p, {})
            else:
                where = ".".join(parts[:i])
                raise SceneError([(where, node, "is a value, not a table")])
    return data


def scene_hash(scene: Scene, fields: Sequence[str] | None = None) -> str:
    """SHA-256 (hex, 16 chars) of the canonical JSON of the scene or of some top-level fields.

    ``scene_hash(scene, ["part", "probe", "target", "mesh"])`` keys the geometry cache.
    """
    d = scene_to_dict(scene)
    if fields is not None:
        d = {k: d.get(k) for k in fields}
    blob = json.dumps(d, sort_keys=True, separators=(",", ":")).encode()
    return hashlib.sha256(blob).hexdigest()[:16]


def with_image_scale(scene: Scene, scale: float) -> Scene:
    """The scene with its camera image scaled by ``scale`` (e.g. 0.5 for half size).

    Focal lengths and the principal point scale with the image so every ray lands on the
    scaled image point; pixel centres stay aligned (``c' = (c + 0.5)·scale − 0.5``). Tests
    and ``--fast`` runs use it to render small images of full-size presets.
    """
    if not scale > 0:
        raise SceneError([("scale", scale, "must be positive")])
    c = scene.camera
    w, h = c.image_size
    overrides = [
        f"camera.image_size=[{max(1, round(w * scale))}, {max(1, round(h * scale))}]",
        f"camera.fx_px={c.fx_px * scale!r}",
        f"camera.fy_px={c.fy_px * scale!r}",
        f"camera.skew_px={c.skew_px * scale!r}",
        f"camera.cx_px={(c.cx_px + 0.5) * scale - 0.5!r}",
        f"camera.cy_px={(c.cy_px + 0.5) * scale - 0.5!r}",
    ]
    return scene_from_dict(apply_overrides(scene_to_dict(scene), overrides))
