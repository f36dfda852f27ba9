"""Work shared between the runs of one study: the same fit and sandwich test made once.

A prior-sensitivity study checks every prior's start and then samples
several of them on the same maneuvers; priors that hold and tie the same
parameters start from the same maximum-likelihood fit under the same noise
model, and that fit's sandwich test is the same too. Inside
:func:`shared_work` each is computed once and handed to every run that asks
for it with the same inputs (the same spectrum and model objects, equal
settings); outside it nothing is kept, so a later call never sees a result
of inputs that have changed since.

The fits are deterministic, so sharing changes no run's draws: a shared fit
is the fit that run would have made. Nothing downstream mutates a fit result
(only :func:`~downwash.estimation.fit` sets its fields, as it makes it).
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator, Sequence
from typing import Any

from downwash.estimation import fit
from downwash.estimation.sandwich_test import sandwich_test

__all__ = ["shared_work"]

_KEPT = 8
"""Most fits (and tests) kept at once: a study has a few prior structures."""

_store: dict[str, list[tuple[tuple[Any, ...], Any, Any]]] | None = None


@contextlib.contextmanager
def shared_work() -> Iterator[None]:
    """Share fits and sandwich tests between the runs made inside the block (nests)."""
    global _store
    if _store is not None:
        yield
        return
    _store = {"fit": [], "test": []}
    try:
        yield
    finally:
        _store = None


def _once(kind: str, objects: Sequence[Any], key: Any, make: Callable[[], Any]) -> Any:
    """``make()``, or the value made earlier in the block for the same objects and key."""
    if _store is None:
        return make()
    entries = _store[kind]
    for held, k, value in entries:
        if len(held) == len(objects) and all(a is b for a, b in zip(held, objects,
                                                                     strict=True)) and k == key:
            return value
    value = make()
    entries.append((tuple(objects), key, value))  # holding the objects keeps their ids
    del entries[:-_KEPT]
    return value


def _frozen(mapping: Any) -> Any:
    """A mapping as a sorted tuple of items (None and other values as they are)."""
    if isinstance(mapping, dict):
        return tuple(sorted((str(k), _frozen(v)) for k, v in mapping.items()))
    if isinstance(mapping, list | tuple):
        return tuple(_frozen(v) for v in mapping)
    return mapping


def fit_once(spectra: Sequence[Any], model: Any, **settings: Any):
    """:func:`~downwash.estimation.fit` of ``spectra`` and ``model``, made once per block."""
    key = tuple(sorted((k, _frozen(v)) for k, v in settings.items()))
    return _once("fit", (model, *spectra), key, lambda: fit(list(spectra), model, **settings))


def sandwich_once(fit_result: Any):
    """:func:`~downwash.estimation.sandwich_test.sandwich_test` of a fit, made once per block."""
    return _once("test", (fit_result,), None, lambda: sandwich_test(fit_result))
