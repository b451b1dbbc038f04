"""The `leglab` command line. With no arguments it runs the live lab (`leglab serve`)."""

from __future__ import annotations

import sys
from typing import Annotated

import tyro

from ..policies.checkpoints import CheckpointError
from .lab_cmd import ExportHtml, Play, Render, Replay, Serve
from .measure_cmd import Bench, Eval, Export, Sim2sim
from .report_cmd import ARGV, Report
from .robots_cmd import Robots
from .train_cmd import Train, compare_with_teacher

__all__ = ["Commands", "Train", "compare_with_teacher", "main"]


Commands = (
    Annotated[Train, tyro.conf.subcommand("train")]
    | Annotated[Eval, tyro.conf.subcommand("eval")]
    | Annotated[Bench, tyro.conf.subcommand("bench")]
    | Annotated[Export, tyro.conf.subcommand("export")]
    | Annotated[Sim2sim, tyro.conf.subcommand("sim2sim")]
    | Annotated[Serve, tyro.conf.subcommand("serve")]
    | Annotated[Play, tyro.conf.subcommand("play")]
    | Annotated[Replay, tyro.conf.subcommand("replay")]
    | Annotated[Render, tyro.conf.subcommand("render")]
    | Annotated[ExportHtml, tyro.conf.subcommand("export-html")]
    | Annotated[Report, tyro.conf.subcommand("report")]
    | Annotated[Robots, tyro.conf.subcommand("robots")]
)


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    ARGV[:] = argv
    if not argv or argv[0].startswith("--") and argv[0] not in ("--help",):
        argv = ["serve", *argv]  # `leglab` alone is the live lab
    try:
        cmd = tyro.cli(Commands, args=argv, prog="leglab")
        cmd()
    except (ValueError, CheckpointError, OSError, RuntimeError) as e:
        print(f"leglab: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("\ninterrupted", file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
