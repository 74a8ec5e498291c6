"""TOML files: read one into a table with an error naming the file, write a table as TOML text."""
from __future__ import annotations

from pathlib import Path

try:
    import tomllib
except ImportError:  # Python 3.10
    import tomli as tomllib

from .errors import ConfigError

__all__ = ["read_toml", "toml_text"]


def read_toml(path: Path, what: str) -> dict:
    """The table of the TOML file ``path``; ConfigError naming the file when it is missing, not
    UTF-8 or not valid TOML (``what`` names the kind of file in the message)."""
    if not path.is_file():
        raise ConfigError("(file)", f"{what} file not found", path)
    try:
        return tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as e:
        raise ConfigError("(syntax)", f"not valid TOML: {e}", path) from None
    except UnicodeDecodeError as e:
        raise ConfigError("(file)", f"not UTF-8 text: {e}", path) from None


def _plain(v):
    """``v`` for the TOML writer: None dropped from tables, paths and other objects as text."""
    if isinstance(v, dict):
        return {str(k): _plain(x) for k, x in v.items() if x is not None}
    if isinstance(v, (list, tuple)):
        return [_plain(x) for x in v]
    if isinstance(v, (bool, int, float, str)):
        return v
    return str(v)


def toml_text(data: dict, comment: str = "") -> str:
    """TOML of ``data`` (tomli-w: strings of any content, multi-line ones included, are quoted
    correctly), after a one-line ``comment`` (newlines in it replaced)."""
    import tomli_w

    head = f"# {' '.join(comment.lstrip('# ').splitlines())}\n" if comment else ""
    return head + tomli_w.dumps(_plain(data))
