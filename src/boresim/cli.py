"""``boresim`` command line: a thin layer, one library call per subcommand.

Argument parsing happens before any heavy import, so ``boresim --help`` answers at once;
each subcommand module in ``boresim.commands`` imports its stage only when it runs.
Exit codes: 0 success, 1 a stage failed (a calibration did not converge, ...), 2 bad input
(a scene field, a missing file), with a one-line message and no traceback.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import sys
from collections.abc import Sequence
from typing import Any

from boresim.errors import DatasetError, StageFailure, UsageError

# name -> (module in boresim.commands, one-line help)
COMMANDS: dict[str, tuple[str, str]] = {
    "scene": ("scene", "validate a scene, print it resolved (TOML or JSON)"),
    "build": ("build", "build the CAD parts: STEP, PLY meshes and features.json"),
    "render": ("render", "render a dataset (images + truth) from a scene"),
    "import": ("importer", "import a real camera's images as a dataset (no truth)"),
    "check": ("check", "check that every frame's truth agrees with its image"),
    "calibrate": ("calibrate", "calibrate camera, laser or projector from a dataset"),
    "measure": ("measure", "measure grooves and wear from stripe images"),
    "reconstruct": ("reconstruct", "reconstruct a point cloud from fringe images"),
    "score": ("score", "score a calibration or measurement result against a dataset's truth"),
    "demo": ("demo", "the end-to-end Shao 2018 pipeline with a report against ground truth"),
    "sweep": ("sweep", "run a parameter sweep: Parquet table, plots and a report"),
    "bench": ("bench", "the regression benchmarks against benchmarks/baselines"),
}


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="boresim",
        description="Synthetic bore-inspection simulator and calibration testbed.",
    )
    p.add_argument("-v", "--verbose", action="count", default=0, help="more log output")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")
    for name, (module, help_) in COMMANDS.items():
        sp = sub.add_parser(name, help=help_, description=help_)
        mod = importlib.import_module(f"boresim.commands.{module}")
        mod.add_arguments(sp)
        sp.set_defaults(_module=module)
    return p


#: output options of the subcommands: attribute → (option, a file or a folder)
_OUTPUTS = {
    "output": ("-o", "file"),
    "yaml": ("--yaml", "file"),
    "json": ("--json", "file"),
    "out": ("-o", "folder"),
}


def _check_outputs(args: argparse.Namespace) -> None:
    """Refuse an output path that cannot be written (a folder given for a file, a file
    where a folder must be) before any work starts."""
    from boresim.commands import output_dir, output_file

    for attr, (option, what) in _OUTPUTS.items():
        value = getattr(args, attr, None)
        if isinstance(value, str):  # (scene's --json is a flag)
            (output_file if what == "file" else output_dir)(value, option)


def _terminate_as_interrupt() -> Any:
    """SIGTERM (a job scheduler, ``kill``) ends a run the way Ctrl-C does: locks released,
    workers stopped, no half-written file (all writes are atomic). Returns the handler it
    replaced (None off the main thread, where signals cannot be set)."""
    import signal
    import threading

    def interrupt(signum: int, frame: object) -> None:
        raise KeyboardInterrupt

    if threading.current_thread() is not threading.main_thread():
        return None
    return signal.signal(signal.SIGTERM, interrupt)


def main(argv: Sequence[str] | None = None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    if not getattr(args, "command", None):
        parser.print_help()
        return 2
    logging.basicConfig(
        level=logging.WARNING - 10 * min(args.verbose, 2),
        format="%(levelname)s %(name)s: %(message)s",
    )
    from boresim.scene import SceneError

    mod = importlib.import_module(f"boresim.commands.{args._module}")
    previous = _terminate_as_interrupt()
    try:
        _check_outputs(args)
        return int(mod.run(args) or 0)
    except SceneError as err:
        print(f"boresim {args.command}: invalid scene\n{err}", file=sys.stderr)
        return 2
    except UsageError as err:
        print(f"boresim {args.command}: {err}", file=sys.stderr)
        return 2
    except DatasetError as err:  # a missing or damaged dataset file, found mid-run
        print(f"boresim {args.command}: {err}", file=sys.stderr)
        return 2
    except StageFailure as err:
        print(f"boresim {args.command}: failed: {err}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"boresim {args.command}: interrupted", file=sys.stderr)
        return 130
    finally:
        if previous is not None:
            import signal

            signal.signal(signal.SIGTERM, previous)


if __name__ == "__main__":
    sys.exit(main())
