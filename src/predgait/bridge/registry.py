"""Handler registry of the OpenSim bridge server (imports neither opensim nor casadi).

A handler is a plain function registered with :func:`handler` in a module
``predgait/bridge/handlers_<topic>.py``; the server imports every such module on start, so
adding a file is all it takes to add methods. Handler signature::

    @handler("method_name", version="1")
    def method_name(model_path: str | None, **params) -> dict:
        ...

- ``model_path``: absolute path of the ``.osim`` file given as ``call(..., model=...)``, or
  ``None``. The handler loads the model itself (``opensim.Model(model_path)``) so it can edit
  it before ``initSystem()`` (e.g. disable muscles).
- ``params``: the keyword arguments of :func:`predgait.bridge.call`, unpickled as sent
  (numpy arrays, lists, str, float, int, bool, None, dicts of those). ``pathlib.Path``
  values arrive as ``str``. Batched inputs carry a leading sample dimension ``S``.
- return: a ``dict`` of numpy arrays, lists, str and scalars (picklable without opensim).
- errors: raise any exception; the server reports its type, message and traceback and the
  client raises :class:`predgait.errors.BridgeError`. ``OpenSimError``-like messages
  (``RuntimeError`` text from SWIG) are passed on verbatim.
- ``version``: bump it whenever the handler's output for the same inputs changes; it is part
  of the cache key. The client reads it *statically* (``ast``, without importing the
  handler module), so it must be a string literal in the decorator call.
"""
from __future__ import annotations

from typing import Callable

#: method name -> (function, version string)
HANDLERS: dict[str, tuple[Callable[..., dict], str]] = {}


def handler(name: str, version: str = "1") -> Callable[[Callable[..., dict]], Callable[..., dict]]:
    """Register ``fn`` as bridge method ``name`` with cache ``version`` (a string literal)."""

    def deco(fn: Callable[..., dict]) -> Callable[..., dict]:
        if name in HANDLERS and HANDLERS[name][0] is not fn:
            raise ValueError(f"bridge method '{name}' registered twice "
                             f"({HANDLERS[name][0].__module__} and {fn.__module__})")
        HANDLERS[name] = (fn, str(version))
        return fn

    return deco
