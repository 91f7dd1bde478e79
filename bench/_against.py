"""The `--against CHECKOUT` argument the benches share: a same-run baseline from another
checkout (say `git worktree add /tmp/main main`)."""

from __future__ import annotations

from pathlib import Path


def split_against(args: list[str]) -> tuple[list[str], Path | None]:
    """(the other arguments, the checkout named by `--against`, or None)."""
    args = list(args)
    if "--against" not in args:
        return args, None
    at = args.index("--against")
    base = Path(args[at + 1]).resolve()
    del args[at : at + 2]
    return args, base
