"""The `scenec` command: compile, render and check `.place` scenes.

Exit codes: 0 ok, 1 scene error (located diagnostics), 2 usage error, 3 POV-Ray failed or is
missing, 70 internal error (one line; `--traceback` shows the stack).
"""

from __future__ import annotations

import argparse
import os
import re
import sys
import time
import traceback
import warnings
from pathlib import Path

from . import __version__
from .progress import Console

EXIT_OK, EXIT_SCENE, EXIT_USAGE, EXIT_POVRAY, EXIT_INTERNAL = 0, 1, 2, 3, 70

EPILOG = """\
exit codes:
  0   success
  1   the scene has errors (printed as file:line:col with the line and a hint)
  2   wrong command-line usage
  3   povray is missing or failed (its own messages are relayed)
  70  internal error in scenec (rerun with --traceback and report it)
"""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # argparse exits 2 on usage errors already; keep its text
        self.print_usage(sys.stderr)
        hint = ""
        if re.search(r"unrecognized arguments: .*\+[WH]\d", message):
            hint = "  hint: scenec runs povray itself: use --width N and --height N\n"
        elif "unrecognized arguments: +" in message or "unrecognized arguments: -" in message:
            hint = "  hint: povray's own options are not passed on; `scenec render --help` lists scenec's\n"
        self.exit(EXIT_USAGE, f"scenec: error: {message}\n{hint}")


def _memory(text: str) -> int:
    from .lang.limits import parse_memory

    try:
        return parse_memory(text)
    except (ValueError, IndexError):
        raise argparse.ArgumentTypeError(f"not a size: {text!r} (write e.g. 4G or 512M)") from None


def _positive(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a whole number: {text!r}") from None
    if not 1 <= value <= 16384:
        raise argparse.ArgumentTypeError(f"must be between 1 and 16384, got {value}")
    return value


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="scenec", description="Compile .place scenes to POV-Ray and render them.",
                     epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--version", action="version", version=f"scenec {__version__}")
    parser.add_argument("--traceback", action="store_true", help="show the stack of an internal error")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True

    def scene_command(name: str, help_text: str) -> argparse.ArgumentParser:
        p = sub.add_parser(name, help=help_text, description=help_text, epilog=EPILOG,
                           formatter_class=argparse.RawDescriptionHelpFormatter)
        p.add_argument("scene", type=Path, help="the .place file")
        p.add_argument("--width", type=_positive, help="render width in pixels; the height follows "
                       "the `image` aspect ratio (the scene's geometry does not change)")
        p.add_argument("--height", type=_positive, help="render height in pixels (with --width: "
                       "the same aspect ratio as `image`)")
        p.add_argument("--camera", metavar="NAME", help="render from this camera (default: the "
                       "scene's first); paths keep the camera they were sketched in")
        talk = p.add_mutually_exclusive_group()
        talk.add_argument("--quiet", "-q", action="store_true",
                          help="print only errors (no progress, result lines or warnings; "
                               "report.json still lists the warnings)")
        talk.add_argument("--verbose", "-v", action="store_true",
                          help="also print each stage's seconds")
        p.add_argument("--memory", type=_memory, metavar="SIZE",
                       help="refuse scenes estimated to need more memory than this (default 4G)")
        return p

    p = scene_command("compile", "parse, build and write build/NAME/NAME.pov, its .inc files "
                      "and report.json")
    p.add_argument("-o", "--outdir", type=Path, help="output folder (default build/NAME)")
    p.add_argument("--export-ffd", action="store_true",
                   help="also write PLACEMENT.ffd.npz: the lattice, knots and placed mesh")
    p = scene_command("render", "compile, then render the scene with povray to a PNG")
    p.add_argument("-o", "--output", type=Path, help="the PNG (default build/NAME/NAME.png)")
    p.add_argument("--outdir", type=Path, help="folder for the compiled files (default build/NAME)")
    p.add_argument("--no-antialias", action="store_true", help="faster, jagged render")
    p.add_argument("--frames", action="store_true",
                   help="render every frame of an animated scene (`animate { ... }`) to "
                   "NAME.fNNN.png and assemble NAME.gif and NAME.mp4 (-o names the GIF)")
    p.add_argument("--jobs", "-j", type=_positive, metavar="N",
                   help="povray processes at once for --frames (default: the machine's cores)")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="with --frames: render the frames on the Dask distributed cluster whose "
                   "scheduler is at ADDRESS (e.g. tcp://10.0.0.5:8786) instead of locally")
    p = scene_command("preview", "draw the camera view without POV-Ray, with each placement's "
                      "path, offsets, ray hits (misses in red) and contact net overlaid")
    p.add_argument("-o", "--output", type=Path, help="the PNG (default build/NAME/NAME.preview.png)")
    p = scene_command("export", "write the placed meshes as OBJ (+ MTL), PLY or GLB files, "
                      "right-handed y up (glTF's convention), welded, with their materials")
    p.add_argument("--format", choices=("obj", "ply", "glb"), default="obj")
    p.add_argument("-o", "--outdir", type=Path, help="output folder (default build/NAME)")
    scene_command("check", "parse and resolve only: report every error, write nothing")
    sub.add_parser("keys", help="list every block's keys with their types and defaults")
    return parser


def _say(args, text: str) -> None:
    """News on stderr: progress and timings (not with --quiet)."""
    args.console.message(text)


def _result(args, text: str) -> None:
    """The line naming what a command wrote, on stdout (not with --quiet)."""
    if not args.console.quiet:
        args.console.close()
        print(text, flush=True)


def _warn(args, warnings) -> None:
    for warning in warnings:
        args.console.warning(warning if isinstance(warning, str) else warning.format())


def _load(args):
    from .lang.resolve import Overrides, load_scene

    if args.scene.suffix != ".place":
        _warn(args, [f"scenec: warning: {args.scene} does not end in .place"])
    start = time.perf_counter()
    scene = load_scene(args.scene, Overrides(args.width, args.height, args.memory, args.camera))
    args.console.timing("load (parse, resolve, build shapes)", time.perf_counter() - start)
    _warn(args, scene.warnings)
    return scene


def _compile(args, scene, outdir: Path):
    from .compile import compile_scene

    start = time.perf_counter()
    result = compile_scene(scene, outdir, _display(args.scene), progress=args.console,
                           export_ffd=getattr(args, "export_ffd", False))
    _warn(args, result.warnings)
    n_inc = sum(1 for f in result.files if f.suffix == ".inc")
    _say(args, f"scenec: wrote {result.pov}, {n_inc} include file(s) and report.json "
               f"in {time.perf_counter() - start:.2f} s")
    return result


def _placed(args, scene):
    from .place.stage import run_placements

    placed, warnings = run_placements(scene, progress=args.console)
    _warn(args, warnings)
    return placed


def preview(args, scene, outdir: Path) -> int:
    from .preview import preview_image, write_png

    png = args.output or outdir / f"{scene.name}.preview.png"
    png.parent.mkdir(parents=True, exist_ok=True)
    write_png(png, preview_image(scene, _placed(args, scene) if scene.placements else []))
    _result(args, f"scenec: preview {png}")
    return EXIT_OK


def export(args, scene, outdir: Path) -> int:
    from .emit.export import export_files
    from .emit.files import write_all

    placed = _placed(args, scene) if scene.placements else []
    if not placed:
        args.console.error("scenec: error: the scene has no placements to export")
        return EXIT_SCENE
    files = export_files(placed, outdir, args.format)
    write_all(files)
    for path in sorted(files):
        _result(args, f"scenec: wrote {path}")
    return EXIT_OK


def _display(path: Path) -> str:
    """The scene as generated headers name it: its file name, so that the bytes written do not
    depend on how (or from where) the path was typed."""
    return path.name


def list_keys() -> str:
    """Every block and shape with its keys, types, defaults and docs (the language's tables)."""
    from .animate import gait
    from .animate import keys as animate_keys
    from .geometry import shapes
    from .keys import Key
    from .lang import schema
    from .place import settings

    blocks = {"image": schema.IMAGE, "camera": schema.CAMERA, "light": schema.LIGHT,
              "path": schema.PATH, "finish": schema.FINISH,
              "solid/model": {**schema.APPEARANCE, **schema.OBJECT_EXTRA,
                              "gait": Key("flag", None, doc="(model only) `gait { ... }`: its own motion "
                                          "by the distance travelled, below")},
              "place": {**settings.PLACE, **schema.APPEARANCE},
              "springs (in place)": settings.SPRINGS, "refine (in place)": settings.REFINE,
              "animate": animate_keys.ANIMATE,
              "gait (in a model: ant)": gait.ANT_GAIT, "gait (in a model: snake)": gait.SNAKE_GAIT,
              "gait (in a model: mesh \"walk_%02d.obj\")": gait.SEQUENCE_GAIT}
    blocks.update({f"shape {n}" + (" (model)" if s.model else ""): schema.shape_keys(s)
                   for n, s in shapes.SHAPES.items()})
    keyable = {"camera": animate_keys.VIEW["camera"], "light": animate_keys.VIEW["light"],
               "place": animate_keys.KEYABLE, "springs (in place)": animate_keys.NESTED["springs"],
               "refine (in place)": animate_keys.NESTED["refine"]}
    lines = []
    for block, keys in blocks.items():
        lines.append(f"{block}:")
        for name, key in keys.items():
            doc = key.doc + (" [keyable]" if name in keyable.get(block, ()) else "")
            if key.default is schema.REQUIRED:
                default = "required"
            elif key.kind == "bool":
                default = f"default {'yes' if key.default else 'no'}"
            elif key.default is None or key.kind == "flag":
                default = ""
            else:
                default = f"default {_fmt(key.default)}"
            lines.append(f"  {name:<14} {schema.describe(key):<30} {default:<22} {doc}".rstrip())
    lines.append("[keyable]: with `animate { frames N }`, takes values at frames "
                 "(`height 0.2 at 0, 0.4 at 23`; whole numbers are rounded per frame)")
    return "\n".join(lines)


def _fmt(value) -> str:
    if isinstance(value, tuple):
        return "<" + ", ".join(_fmt(v) for v in value) + ">"
    return f"{value:g}" if isinstance(value, float) else str(value)


class OutputError(Exception):
    """An output path that cannot be written: the message names the path and the reason."""


def _writable_folder(folder: Path, what: str) -> None:
    """Raise OutputError unless `folder` is (or can be made as) a writable folder."""
    probe = folder
    while not probe.exists():  # a broken link is fine: a compile replaces the link
        if probe.parent == probe:
            break
        probe = probe.parent
    if probe.exists() and not probe.is_dir():
        reason = "is a file, not a folder" if probe == folder else f"`{probe}` is a file, not a folder"
        raise OutputError(f"{what} `{folder}`: {reason}")
    if not os.access(probe, os.W_OK | os.X_OK):
        reason = "is read-only" if probe == folder else f"`{probe}` is read-only"
        raise OutputError(f"{what} `{folder}`: {reason} (no permission to write)")


def check_outputs(args, name: str) -> None:
    """Every output path of the command, checked before any work (exit 1 with the reason)."""
    command = args.command
    if command in ("compile", "render", "export"):
        outdir = getattr(args, "outdir", None) or Path("build") / name
        _writable_folder(outdir, "cannot write the output folder")
    if command in ("render", "preview") and args.output is not None:
        if args.output.is_dir():
            raise OutputError(f"cannot write the image `{args.output}`: it is a folder",)
        _writable_folder(args.output.parent, f"cannot write the image `{args.output}` into")


def run(args) -> int:
    if args.command == "keys":
        print(list_keys())
        return EXIT_OK
    if args.command != "check":
        check_outputs(args, args.scene.stem)
    scene = _load(args)
    if args.command == "check":
        _say(args, f"scenec: {args.scene}: ok ({len(scene.solids)} solids, {len(scene.models)} "
                   f"models, {len(scene.placements)} placements)")
        return EXIT_OK
    outdir = getattr(args, "outdir", None) or Path("build") / scene.name
    if args.command == "preview":
        return preview(args, scene, outdir)
    if args.command == "export":
        return export(args, scene, outdir)
    if getattr(args, "scheduler", None) and not args.frames:
        print("scenec: error: --scheduler sends frames to a cluster: use it with --frames",
              file=sys.stderr)
        return EXIT_USAGE
    if getattr(args, "frames", False) and scene.animation is None:
        print(f"scenec: error: {args.scene} has no `animate {{ frames N }}` block: --frames renders "
              "animations", file=sys.stderr)
        return EXIT_USAGE
    if getattr(args, "scheduler", None):
        from .animate.cluster import check_reachable

        check_reachable(args.scheduler)  # before placing every frame, not after
    result = _compile(args, scene, outdir)
    if args.command == "compile":
        return EXIT_OK
    if getattr(args, "frames", False):
        from .animate.cli import render_frames_command

        return render_frames_command(args, scene, result, outdir)
    from .render import render

    png = args.output or outdir / f"{scene.name}.png"
    start = time.perf_counter()
    _say(args, f"scenec: rendering {scene.width}x{scene.height} with povray ...")
    rendered = render(result.pov, png, scene.width, scene.height, antialias=not args.no_antialias,
                      sources=result.sources, progress=args.console)
    seconds = time.perf_counter() - start
    args.console.timing("render (POV-Ray)", seconds)
    _warn(args, rendered.warnings)
    _result(args, f"scenec: rendered {png} in {seconds:.1f} s")
    return EXIT_OK


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    from .lang.errors import SceneError
    from .lang.resolve import OverrideError
    from .render import PovrayError

    # stderr: bars (a terminal only), news and warnings unless -q, stage seconds with -v
    console = args.console = Console(sys.stderr, quiet=getattr(args, "quiet", False),
                                     verbose=getattr(args, "verbose", False))
    try:
        with warnings.catch_warnings():
            if not args.traceback:  # library warnings are not the user's business (issue 13)
                warnings.simplefilter("ignore")
            return run(args)
    except OutputError as exc:
        console.error(f"scenec: error: {exc}")
        return EXIT_SCENE
    except OverrideError as exc:
        print(f"scenec: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except SceneError as exc:
        console.error(exc.format())
        return EXIT_SCENE
    except PovrayError as exc:
        console.error(f"scenec: {exc}")
        return EXIT_POVRAY
    except KeyboardInterrupt:
        console.error("scenec: interrupted")
        return 130
    except Exception as exc:  # the one place that turns a bug into exit 70
        console.close()
        if getattr(args, "traceback", False):
            traceback.print_exc()
        else:
            print(f"scenec: internal error: {type(exc).__name__}: {exc} (rerun with --traceback)",
                  file=sys.stderr)
        return EXIT_INTERNAL
    finally:
        console.close()


if __name__ == "__main__":
    sys.exit(main())
