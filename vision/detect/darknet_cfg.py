"""Darknet ``.cfg`` files: parse them into a list of sections, and write them back.

A cfg is a sequence of ``[section]`` headers each followed by ``key=value``
lines; ``#`` and ``;`` start comments. The first section is ``[net]`` (input
size, channels, training hyper-parameters); the others are layers, in order.
"""

from __future__ import annotations

import pathlib


class CfgError(ValueError):
    """A malformed or unsupported Darknet cfg."""


def parse_cfg(source) -> list[dict]:
    """Sections of a cfg as dicts with a ``type`` key ("net", "convolutional", ...).

    ``source`` is a path or the cfg text itself (anything with a newline).
    Values stay strings; see :func:`get_int`, :func:`get_ints`.
    """
    text = source if isinstance(source, str) and "\n" in source else pathlib.Path(source).read_text()
    sections: list[dict] = []
    for n, raw in enumerate(text.splitlines(), 1):
        line = raw.split("#")[0].split(";")[0].strip()
        if not line:
            continue
        if line.startswith("["):
            if not line.endswith("]"):
                raise CfgError(f"line {n}: unterminated section header {raw!r}")
            sections.append({"type": line[1:-1].strip().lower()})
        elif "=" in line:
            if not sections:
                raise CfgError(f"line {n}: option before the first [section]")
            key, value = line.split("=", 1)
            sections[-1][key.strip()] = value.strip()
        else:
            raise CfgError(f"line {n}: expected key=value, got {raw!r}")
    if not sections or sections[0]["type"] not in ("net", "network"):
        raise CfgError("a Darknet cfg starts with a [net] section")
    return sections


def write_cfg(sections: list[dict], path) -> None:
    lines = []
    for s in sections:
        lines.append(f"[{s['type']}]")
        lines += [f"{k}={v}" for k, v in s.items() if k != "type"]
        lines.append("")
    pathlib.Path(path).write_text("\n".join(lines))


def get_int(section: dict, key: str, default=None) -> int:
    if key not in section:
        if default is None:
            raise CfgError(f"[{section['type']}] lacks {key}=")
        return default
    try:
        return int(section[key])
    except ValueError:
        raise CfgError(f"[{section['type']}] {key}={section[key]!r} is not an integer") from None


def get_ints(section: dict, key: str) -> list[int]:
    try:
        return [int(v) for v in section[key].split(",") if v.strip()]
    except (KeyError, ValueError):
        raise CfgError(f"[{section['type']}] needs a list of integers in {key}=") from None
