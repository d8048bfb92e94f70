"""What the commands (``symmrl.train``, ``symmrl.eval``, ``symmrl.view``) share.

Task names and their settings' ``--help`` text, ``--env KEY=VALUE`` task overrides
(`parse_overrides`; the values go through the one checked config mechanism,
`symmrl.config.replace_checked`, when the task is built), and the way a command reports
a bad setting (`call`: ``error: ...`` on stderr, exit code 2). No command imports
another.
"""

from __future__ import annotations

import contextlib
import io
import re
import sys
from collections.abc import Callable, Sequence
from typing import Any

import yaml

__all__ = ["box_message", "call", "check_task", "parse_overrides", "task_help", "task_names",
           "tyro_cli"]


def task_names() -> tuple[str, ...]:
    from symmrl.envs import names

    return names()


def check_task(task: str) -> None:
    """Raises ValueError naming the registered tasks if ``task`` is not one (a planned
    task not written yet says so)."""
    from symmrl.envs import names
    from symmrl.envs.registry import is_task

    tasks = task_names()
    if is_task(task):
        return
    if task in names(planned=True):
        raise ValueError(f"task {task!r} is not implemented yet; choose one of: "
                         f"{', '.join(tasks)}")
    raise ValueError(f"unknown task {task!r}; choose one of: {', '.join(tasks)}")


def task_help(task: str) -> str:
    """The ``--env`` keys of ``task`` with types, defaults and docs ('' if unavailable)."""
    from symmrl.config import describe
    from symmrl.envs import spec

    try:
        cfg = spec(task).config_cls()
    except (KeyError, NotImplementedError):
        return ""
    lines = describe(cfg)
    return (f"task settings of {task} (--env KEY=VALUE; nested: KEY.SUB=VALUE):\n"
            + "\n".join(f"  {line}" for line in lines))


def parse_overrides(items: Sequence[str]) -> dict[str, Any]:
    """``["KEY=VALUE", ...]`` to a dict, each value parsed as YAML (``1`` int, ``a`` str);
    a dotted key nests (``reward_scales.upright=2`` → ``{"reward_scales": {"upright": 2}}``).

    Raises:
      ValueError: on an item without ``=``.
    """
    from symmrl.config import merge_overrides

    out: dict[str, Any] = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise ValueError(f"an override must be KEY=VALUE, got {item!r}")
        nested: Any = yaml.safe_load(value)
        for part in reversed(key.split(".")):
            nested = {part: nested}
        out = merge_overrides(out, nested)
    return out


def call(fn: Callable[..., Any], *args: Any) -> tuple[Any, int | None]:
    """``(fn(*args), None)``, or ``(None, exit code)`` when it fails on a setting: tyro's
    ``--help`` or parse errors (its code), a ValueError / KeyError / NotImplementedError
    (``error: ...`` printed to stderr, code 2)."""
    try:
        return fn(*args), None
    except SystemExit as e:
        return None, int(e.code or 0)
    except (ValueError, KeyError, NotImplementedError) as e:
        msg = e.args[0] if isinstance(e, KeyError) and e.args else e
        print(f"error: {msg}", file=sys.stderr)
        return None, 2


def tyro_cli(*args: Any, **kwargs: Any) -> Any:
    """``tyro.cli(*args, **kwargs)``, with a parse or validation error printed as one line
    ``error: ...`` on stderr (tyro draws a box of several lines) before its
    ``SystemExit(2)``; ``--help`` and other output pass through unchanged."""
    import tyro

    buf = io.StringIO()
    try:
        with contextlib.redirect_stderr(buf):
            return tyro.cli(*args, **kwargs)
    except SystemExit as e:
        text, buf = buf.getvalue(), io.StringIO()
        if e.code not in (0, None) and text.strip():
            print(f"error: {box_message(text)}", file=sys.stderr, flush=True)
        else:
            sys.stderr.write(text)
        raise
    finally:
        sys.stderr.write(buf.getvalue())


_RULE = re.compile(r"^[\s│|]*[─-]{3,}[\s│|]*$")


def box_message(text: str) -> str:
    """The message of one of tyro's error boxes as one line: its first section (the
    error), plus the flags of a "Perhaps you meant" section. On a terminal the box is
    drawn with box characters, its title in the top edge; elsewhere the title is a line
    of its own above a rule of dashes."""
    sections: list[list[str]] = [[]]
    for line in text.splitlines():
        if line.lstrip().startswith(("╭", "╰")):
            continue
        if _RULE.match(line):
            sections.append([])
            continue
        if line.strip():
            sections[-1].append(line.replace("│", " ").strip())
    if "╭" not in text and len(sections) > 1 and len(sections[0]) == 1:
        sections = sections[1:]  # the title line
    first = " ".join(" ".join(sections[0]).split())
    m = re.match(r"^Error parsing ([^:]*): ", first)
    if m:  # "--num-envs: ..." (with the type below); a dataclass's own check: its message
        first = first[m.end():]
        if m.group(1).startswith("-"):
            first = f"{m.group(1)}: {first}"
    for section in sections[1:]:
        if section and section[0].startswith("Argument helptext") and len(section) > 1:
            usage = section[1]  # e.g. "--num-envs INT"
            first = re.sub(r"^\S+: ", f"{usage}: ", first, count=1)
        if section and section[0].startswith("Perhaps you meant"):
            flags = [ln.split()[0] for ln in section[1:] if ln.startswith("-")]
            if flags:
                first += f"; perhaps you meant {' or '.join(flags)}"
    return f"{first} (--help lists the options)"
