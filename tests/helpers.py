"""Small helpers for tests: run the CLI in-process and list files under a folder."""

from __future__ import annotations

from pathlib import Path

from scenec.cli import main


def run_cli(capsys, *args: str) -> tuple[int, str, str]:
    """(exit code, stdout, stderr) of `scenec ARGS`."""
    try:
        code = main([str(a) for a in args])
    except SystemExit as exc:  # argparse exits for usage errors and --version
        code = exc.code if isinstance(exc.code, int) else 1
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def files_under(folder: Path) -> list[Path]:
    return sorted(p for p in Path(folder).rglob("*") if p.is_file())
