"""A fuzz of scene fields: any leaf of a preset replaced by a hostile value (non-finite,
extreme, of the wrong type, a table, a list) is either a valid scene or a clear
:class:`SceneError`, within a deadline, and ``boresim scene`` on it exits 0 or 2 without a
traceback. A scene that is accepted also goes through what every run does next (the
as-built draw, the nominal rig, the resource check) without an error."""

from __future__ import annotations

import contextlib
import io
import json
import math
import os
import signal
import tomllib
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from boresim.cli import main
from boresim.resources import check_render
from boresim.rig import as_built, nominal_rig
from boresim.scene import SceneError, load_scene, scene_from_dict, scene_to_dict

REPO = Path(__file__).resolve().parents[2]
PRESETS = sorted((REPO / "scenes").glob("*.toml"))
BASES = {p.stem: scene_to_dict(load_scene(p)) for p in PRESETS}


def _leaves(d: Any, prefix: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    if isinstance(d, dict):
        return [leaf for k, v in d.items() for leaf in _leaves(v, (*prefix, k))]
    if isinstance(d, list) and d and any(isinstance(v, dict | list) for v in d):
        return [leaf for i, v in enumerate(d) for leaf in _leaves(v, (*prefix, i))]
    return [prefix]


LEAVES = {name: _leaves(d) for name, d in BASES.items()}

HOSTILE = st.one_of(
    st.sampled_from(
        [math.nan, math.inf, -math.inf, 1e308, -1e308, 1e-308, 0.0, -0.0, 1e30, -1e30, 2**63]
    ),
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(min_value=-(2**70), max_value=2**70),
    st.booleans(),
    st.none(),
    st.text(max_size=8),
    st.lists(st.floats(allow_nan=True), max_size=6),
    st.lists(st.integers(min_value=-(10**6), max_value=10**6), max_size=6),
    st.dictionaries(st.text(max_size=4), st.integers(), max_size=2),
)


@st.composite
def mutated(draw: st.DrawFn) -> dict[str, Any]:
    name = draw(st.sampled_from(sorted(BASES)))
    d = json.loads(json.dumps(BASES[name]))
    for _ in range(draw(st.integers(min_value=1, max_value=2))):
        path = draw(st.sampled_from(LEAVES[name]))
        node = d
        for k in path[:-1]:
            node = node[k]
        old = node[path[-1]]
        if isinstance(old, int | float) and not isinstance(old, bool) and draw(st.booleans()):
            # a plausible typo: the value scaled or its sign flipped (often still valid, so
            # the accepted path is exercised too)
            scale = draw(st.sampled_from([-1.0, 0.0, 0.5, 2.0, 10.0, 1000.0]))
            node[path[-1]] = type(old)(old * scale)
        else:
            node[path[-1]] = draw(HOSTILE)
    return d


#: wall-clock limit of one case (s): a hang is interrupted and fails the case
CASE_TIMEOUT_S = 20


@contextlib.contextmanager
def time_limit(seconds: int) -> Iterator[None]:
    """Interrupt the block after ``seconds`` (SIGALRM) with a TimeoutError."""

    def expire(signum: int, frame: object) -> None:
        raise TimeoutError(f"a scene case ran past {seconds} s (a hang)")

    previous = signal.signal(signal.SIGALRM, expire)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)


@settings(
    max_examples=int(os.environ.get("BORESIM_FUZZ_EXAMPLES", "150")),
    deadline=5000,  # ms per case: a slow case fails, a hang is interrupted (time_limit)
    suppress_health_check=[HealthCheck.too_slow],
)
@given(mutated())
def test_a_hostile_field_gives_a_scene_or_a_scene_error(d: dict[str, Any]) -> None:
    with time_limit(CASE_TIMEOUT_S):
        try:
            scene = scene_from_dict(d)
        except SceneError as err:
            assert str(err).strip()
            return
        built = as_built(scene)
        nominal_rig(built)
        try:
            check_render(scene)
        except SceneError as err:
            assert "image_size" in str(err) or "projector.resolution" in str(err)


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return (
            "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf") if math.isinf(v) else repr(v)
        )
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{json.dumps(k)} = {_toml_value(x)}" for k, x in v.items()) + "}"
    if v is None:
        return '""'
    return json.dumps(v) if isinstance(v, str) else str(v)


@settings(max_examples=60, deadline=5000, suppress_health_check=[HealthCheck.too_slow])
@given(
    st.sampled_from([p.stem for p in PRESETS]),
    st.data(),
)
def test_the_scene_command_never_tracebacks_on_a_hostile_override(
    name: str, data: st.DataObject
) -> None:
    path = data.draw(st.sampled_from(LEAVES[name]))
    value = _toml_value(data.draw(HOSTILE))
    try:
        tomllib.loads(f"v = {value}")
    except tomllib.TOMLDecodeError:
        value = json.dumps(value)  # what the shell would pass as text
    override = ".".join(str(p) for p in path) + "=" + value
    err = io.StringIO()
    with (
        time_limit(CASE_TIMEOUT_S),
        contextlib.redirect_stdout(io.StringIO()),
        contextlib.redirect_stderr(err),
    ):
        rc = main(["scene", str(REPO / "scenes" / f"{name}.toml"), "--set", override])
    assert rc in (0, 2), err.getvalue()
