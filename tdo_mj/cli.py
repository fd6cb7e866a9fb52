"""The ``tdo-mj`` command. Each subcommand is a thin shell over a library function;
a UserError becomes one line on stderr and exit status 2."""

import argparse
import re
import sys
from collections.abc import Sequence

from tdo_mj.errors import UserError

_NUM = r"(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?"
# "-74.3-131j" is a value (a complex pole), not an option.
_NEGATIVE_NUMBER = re.compile(rf"^-{_NUM}([-+]{_NUM}[jJ])?$|^-{_NUM}[jJ]$")


class _Parser(argparse.ArgumentParser):
    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = _NEGATIVE_NUMBER

    def error(self, message: str) -> None:  # one line, exit 2, no usage block
        raise UserError(f"{self.prog}: {message}")


def _check_model(args: argparse.Namespace) -> int:
    from tdo_mj import checkmodel

    if args.states < 1:
        raise UserError(f"--states: must be ≥ 1 (random states to compare at), got "
                        f"{args.states}")
    return checkmodel.run(args.model, n_states=args.states, seed=args.seed)


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="tdo-mj", description=__doc__)
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    c = sub.add_parser("check-model", help="identify a model's parameters and check its dynamics")
    c.add_argument("model", help="MJCF file (e.g. assets/flexarm.xml)")
    c.add_argument("--states", type=int, default=200, help="random states to compare at")
    c.add_argument("--seed", type=int, default=0)
    c.set_defaults(func=_check_model)
    for register in _extra_commands():
        register(sub)
    return p


def _extra_commands() -> list:
    """Subcommands contributed by other modules (each adds its parser)."""
    from tdo_mj.commands import REGISTRY

    return REGISTRY


def _mujoco_warning(msg: str) -> None:
    """MuJoCo's warnings go to stderr, not to stdout and ./MUJOCO_LOG.TXT (a run reports the
    divergence they signal in its table and files)."""
    print(f"MuJoCo warning: {msg}", file=sys.stderr)


def main(argv: Sequence[str] | None = None) -> int:
    """in: argv.  out: exit status (0 ok, 1 a check failed or traces differ, 2 bad input)."""
    import mujoco

    mujoco.set_mju_user_warning(_mujoco_warning)
    try:
        args = build_parser().parse_args(argv)
        return int(args.func(args) or 0)
    except UserError as e:
        print(f"tdo-mj: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("tdo-mj: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
