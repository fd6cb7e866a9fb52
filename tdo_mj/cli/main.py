"""The ``tdo-mj`` command: each subcommand parses its arguments, calls a function of
:mod:`tdo_mj.apps.service` and prints; a UserError becomes one line on stderr and exit 2."""

import argparse
import os
import re
import sys
import warnings
from collections.abc import Sequence

from tdo_mj.base import defaults as D
from tdo_mj.base.errors import UserError

_NUM = r"(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?"
# "-74.3-131j" is a value (a complex pole), not an option.
_NEGATIVE_NUMBER = re.compile(rf"^-{_NUM}([-+]{_NUM}[jJ])?$|^-{_NUM}[jJ]$")


class _Parser(argparse.ArgumentParser):
    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = _NEGATIVE_NUMBER

    def error(self, message: str) -> None:  # one line, exit 2, no usage block
        sub = self.prog.removeprefix("tdo-mj").strip()
        raise UserError(f"{sub}: {message}" if sub else message)


def _check_model(args: argparse.Namespace) -> int:
    from tdo_mj.apps import checkmodel
    from tdo_mj.base.schema import num

    num(args.states, "--states", lo=1, hi=MAX_STATES, integer=True)  # random states compared
    return checkmodel.run(args.model, n_states=args.states, seed=args.seed)


MAX_STATES = 10**5  # check-model --states: at most 500 times the default 200


DESCRIPTION = """Simulate observer-based control of stiff robots in MuJoCo at 1 kHz: run a
scenario (robot, sensor, observers, controller) and record it, sweep it, linearise its
sampled loop, reproduce Lee & Chang's time delay observer paper.

start with:  tdo-mj run scenarios/flexarm-ioltdc-paper.yaml
then:        tdo-mj view logs/flexarm-ioltdc-paper
help:        tdo-mj COMMAND --help;  scenarios/README.md documents every scenario key"""

EXAMPLES = {
    "run": "tdo-mj run scenarios/scara-tdc-paper.yaml --out logs",
    "sweep": "tdo-mj sweep sweeps/arm-alpha-noise.yaml --out logs",
    "analyze": "tdo-mj analyze scenarios/flexarm-ioltdc-paper.yaml --json",
    "tune": "tdo-mj tune scenarios/flexjoint-iolc.yaml --variant tdo --out tuned.yaml",
    "view": "tdo-mj view logs/flexarm-ioltdc-paper    (no display: tdo-mj view --web logs/…)",
    "diff": "tdo-mj diff logs/scara-tdc-paper tests/golden/scara-tdc-paper --rtol 1e-9",
    "golden": "tdo-mj golden scenarios/*.yaml --out tests/golden --decimate 20",
    "report": "tdo-mj report --duration-scale 0.2   # a quick look",
    "compare": "tdo-mj compare --quick --robots scara   # a quick look; the full protocol: "
               "tdo-mj compare",
    "design-gains": "tdo-mj design-gains --poles -300 -100 -60 -40 -20 --L 0.001   # n + 1 = 5 "
                    "poles: the arm and the single flexible joint (n = 4); 3 for the SCARA",
    "check-model": "tdo-mj check-model assets/flexjoint.xml",
}


DEBUG_HELP = ("with an error, print the traceback of what caused it (a plug-in's own file "
              "and line) before its one line; also TDO_MJ_DEBUG=1")


def build_parser() -> argparse.ArgumentParser:
    from tdo_mj import __version__

    p = _Parser(prog="tdo-mj", description=DESCRIPTION,
                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--version", action="version", version=f"tdo-mj {__version__}")
    p.add_argument("--debug", action="store_true", help=DEBUG_HELP)
    sub = p.add_subparsers(dest="command", parser_class=_Parser, metavar="COMMAND")
    c = sub.add_parser("check-model", help="identify a model's parameters and check its dynamics")
    c.add_argument("model", help="MJCF file (e.g. assets/flexarm.xml)")
    c.add_argument("--states", type=int, default=D.CHECK_STATES,
                   help=f"random states to compare at (default {D.CHECK_STATES})")
    c.add_argument("--seed", type=int, default=D.CHECK_SEED,
                   help=f"their random seed (default {D.CHECK_SEED})")
    c.set_defaults(func=_check_model)
    for register in _extra_commands():
        register(sub)
    helps = {a.dest: a.help for a in sub._choices_actions}
    for name, sp in sub.choices.items():  # each: its one-line description and an example
        sp.description = helps.get(name)
        sp.epilog = f"example:\n  {EXAMPLES[name]}" if name in EXAMPLES else None
        sp.formatter_class = argparse.RawDescriptionHelpFormatter
        sp.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                        help=DEBUG_HELP)  # also after the command (the global flag's)
    return p


def _extra_commands() -> list:
    """Subcommands contributed by other modules (each adds its parser)."""
    from tdo_mj.cli.commands import REGISTRY

    return REGISTRY


def _mujoco_warning(msg: str) -> None:
    """MuJoCo's warnings go to stderr, not to stdout and ./MUJOCO_LOG.TXT (a run reports the
    divergence they signal in its table and files), naming the variant(s) running."""
    from tdo_mj.core import loop

    who = f" ({loop.RUNNING})" if loop.RUNNING else ""
    print(f"MuJoCo warning{who}: {msg}", file=sys.stderr)


def _debug(args: argparse.Namespace | None) -> bool:
    """out: whether ``--debug`` or ``TDO_MJ_DEBUG=1`` asks for tracebacks."""
    return bool(getattr(args, "debug", False)) or os.environ.get("TDO_MJ_DEBUG", "") == "1"


def main(argv: Sequence[str] | None = None) -> int:
    """in: argv.  out: exit status (0 ok, 1 a check failed or traces differ, 2 bad input).
    Python warnings (numpy's RuntimeWarnings: an overflow on the way to the check that
    refuses the value) are held while the command runs: a refusal (exit 2) is its one line
    alone, any other end prints them after the command's own output."""
    refused = False
    with warnings.catch_warnings(record=True) as held:
        try:
            code = _command(argv)
            refused = code == 2
            return code
        finally:
            if not refused:
                for w in held:
                    sys.stderr.write(warnings.formatwarning(w.message, w.category, w.filename,
                                                            w.lineno, w.line))


def _command(argv: Sequence[str] | None) -> int:
    """in: argv.  out: the command's exit status; a UserError is its one line and 2."""
    import mujoco

    mujoco.set_mju_user_warning(_mujoco_warning)
    args = None
    try:
        parser = build_parser()
        args = parser.parse_args(argv)
        if args.command is None:  # no command: the usage, once
            parser.print_help(sys.stderr)
            return 2
        code = int(args.func(args) or 0)
        sys.stdout.flush()  # inside the try: a reader gone before the flush is handled too
        return code
    except BrokenPipeError:  # the reader went away (| head): stop quietly
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 0
    except UserError as e:
        if _debug(args) and e.__cause__ is not None:
            import traceback

            traceback.print_exception(e.__cause__, file=sys.stderr)
        print(f"tdo-mj: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("tdo-mj: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
