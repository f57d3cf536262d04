"""Dataclass fields as declarative keys: the scene schema of a load or an observable, read from its class.

A load (:mod:`granresp.response.loads`) or an observable
(:mod:`granresp.workflow.observables`) is a frozen dataclass whose fields are
its parameters; :func:`scene_fields` turns them into the keys a scene may set,
so that a field added to the class is a key with no other edit. A field's
scene type is read from its annotation (``float`` → ``"number"``, ``int`` →
``"int"``, ``bool``, ``str``, ``list[str]`` → ``"strs"``, ``list[int]`` → ``"ints"``;
``X | None`` as ``X``) or from its metadata ``{"scene": kind}`` (e.g. ``"vec2"`` for a
force, ``"strs"``/``"ints"`` for a tuple default);
metadata ``{"range": (predicate, what)}`` adds a range check of given values,
``{"choices": callable}`` the values allowed, and ``{"scene_default": v}`` a
scene default other than the field's.
"""

from __future__ import annotations

import dataclasses
import typing
from dataclasses import dataclass

__all__ = ["SceneField", "scene_fields"]


@dataclass(frozen=True)
class SceneField:
    """One parameter of a class as a scene key.

    Attributes
    ----------
    name : str
    kind : str
        The scene's type of the value: ``"number"``, ``"int"``, ``"bool"``, ``"str"``, ``"strs"``, ``"ints"``,
        ``"vec2"``.
    default : object
        The value a scene that omits the key gets (tuples as lists, the TOML array).
    rule : (callable, str) or None
        A range check of a given value and what it must be.
    choices : tuple or None
        The values allowed (e.g. a boundary's names).
    """

    name: str
    kind: str
    default: object
    rule: tuple | None = None
    choices: tuple | None = None


_KINDS = {float: "number", int: "int", bool: "bool", str: "str"}


def _scene_kind(f, hint) -> str:
    if "scene" in f.metadata:
        return f.metadata["scene"]
    args = [a for a in typing.get_args(hint) if a is not type(None)] if typing.get_origin(hint) is not list else []
    for a in args or [hint]:
        if a in _KINDS:
            return _KINDS[a]
        if typing.get_origin(a) is list and typing.get_args(a) == (str,):
            return "strs"
        if typing.get_origin(a) is list and typing.get_args(a) == (int,):
            return "ints"
    raise TypeError(f"field {f.name!r} ({hint}) has no scene type: give it metadata={{'scene': kind}}")


def scene_fields(cls) -> list[SceneField]:
    """The scene keys of dataclass ``cls`` (a load, a boundary), one per init field, in field order.

    See the module docstring.

    Returns
    -------
    list of SceneField
        Name, kind, default, choices and rule of each key.
    """
    hints = typing.get_type_hints(cls)
    out = []
    for f in dataclasses.fields(cls):
        if not f.init:
            continue
        default = f.default if f.default is not dataclasses.MISSING else f.default_factory()
        if "scene_default" in f.metadata:
            default = f.metadata["scene_default"]
        if isinstance(default, tuple):
            default = list(default)
        choices = f.metadata.get("choices")
        out.append(
            SceneField(f.name, _scene_kind(f, hints[f.name]), default, f.metadata.get("range"), choices and choices())
        )
    return out
