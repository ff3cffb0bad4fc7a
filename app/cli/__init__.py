"""The ``lcn`` command: one module per command group, each a thin client of the job specs and
services (no business logic here).

Bad arguments exit with code 2 and a message naming the argument (argparse's convention, and the
same for a :class:`~lcn_core.errors.ConfigError` raised by a spec or the library).
"""

from __future__ import annotations

import argparse
import gc
import sys
from collections.abc import Sequence

from app.cli import (
    bend,
    devices,
    evaluate,
    export,
    identify,
    lab,
    mission,
    registry,
    rig,
    serve,
    sim,
    sweep,
    train,
    vision,
)
from lcn_core.errors import ConfigError

COMMAND_GROUPS = (
    serve,
    sim,
    train,
    evaluate,
    identify,
    devices,
    lab,
    vision,
    rig,
    bend,
    sweep,
    registry,
    export,
    mission,
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="lcn", description="lcn-lab: light-driven soft micro-robot control."
    )
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for group in COMMAND_GROUPS:
        group.add(commands)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    from pydantic import ValidationError

    from app.db.engine import RegistryUnavailable

    try:
        return args.run(args)
    except ConfigError as error:
        parser.exit(2, f"lcn {args.command}: error: {error}\n")
    except ValidationError as error:  # a bad LCN_* setting or config-file value
        problems = "; ".join(
            f"LCN_{'_'.join(str(p) for p in e['loc']).upper()}: {e['msg']}" for e in error.errors()
        )
        parser.exit(2, f"lcn {args.command}: error: {problems}\n")
    except RegistryUnavailable as error:
        parser.exit(1, f"lcn {args.command}: error: {error}\n")
    finally:
        # the command is done: the interpreter's exit need not walk every object torch and scipy
        # made in its last garbage collections (1.5 to 3 s of a 2-core machine's CPU a command)
        gc.freeze()
    return 0


if __name__ == "__main__":
    sys.exit(main())
