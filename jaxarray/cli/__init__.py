"""Command line: ``jaxarray simulate``, ``sensitivity``, ``sweep``, ``plot``, ``optimize``, ``robust``,
``reproduce``, ``params``; one module per command (its ``add_parser`` and ``run``), what they share in
``_options``.

Exit codes: 0 success; 2 bad input (message ``error: ...`` on stderr, nothing compiled);
3 the run failed (diverged); 130 a sweep was interrupted (Ctrl-C; finished chunks are kept).
"""

from __future__ import annotations

import argparse
import re
import sys
import warnings
from collections.abc import Sequence

from ..simulate import simulate  # what `jaxarray simulate` runs (looked up here at each call: replaceable)
from . import optimize, params, plot, reproduce, robust, sensitivity, simulation, sweep
from ._options import (
    MAX_DESIGN_STEPS,
    MAX_OUTPUT_BYTES,
    PARAM_UNITS,
    check_work,
    check_writable,
    expected_errors,
    one_line,
    parse_angle,
    parse_set,
    use_compile_cache,
)

__all__ = ["main", "build_parser", "parse_angle", "parse_set", "PARAM_UNITS", "check_work", "check_writable",
           "MAX_DESIGN_STEPS", "MAX_OUTPUT_BYTES"]

#: The commands in the order of the help, each module with ``add_parser(sub)`` and ``run(args)``.
_COMMANDS = {"simulate": simulation, "sensitivity": sensitivity, "sweep": sweep, "plot": plot,
             "optimize": optimize, "robust": robust, "reproduce": reproduce, "params": params}


class _Exit(Exception):
    def __init__(self, code: int):
        self.code = code


class _Parser(argparse.ArgumentParser):
    """argparse that reports ``error: <message>`` and never calls ``sys.exit`` itself, and that reads a value
    starting with a minus and a digit (``--residual-preload -1pi``, ``--dt -1e-3``) as a value, not an option, so
    that the value's own check names it (Python 3.11's argparse takes only plain decimals such as -1.5 for
    negative numbers; 3.13's rule is this one)."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = re.compile(r"-\.?\d")

    def error(self, message: str):  # type: ignore[override]
        self.print_usage(sys.stderr)
        print(f"error: {message}", file=sys.stderr)
        raise _Exit(2)

    def exit(self, status: int = 0, message: str | None = None):  # type: ignore[override]
        if message:
            print(message, file=sys.stderr, end="")
        raise _Exit(status)


def build_parser() -> argparse.ArgumentParser:
    """The parser of the ``jaxarray`` command line; it raises instead of exiting (``main`` handles that)."""
    parser = _Parser(
        prog="jaxarray",
        description="Simulate the deployment of a two-panel solar array with clearance joints "
                    "(JAX; SI units throughout).",
        epilog="Exit codes: 0 ok, 2 invalid input or an unusable file (a one-line 'error: ...' naming the "
               "parameter or file), 3 the simulation failed (diverged), 130 a sweep was interrupted (rerun it "
               "with --resume). A Python traceback is never expected: it is a bug, please report it. "
               "Run `jaxarray COMMAND --help` for the options of a command.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser,
                                help="'simulate' (one run), 'sensitivity' (gradients of the indices), "
                                     "'sweep' (many designs), 'plot' (a sweep's figures), "
                                     "'optimize' (surrogates + ASA + NSGA-II on a sweep), 'robust' (optimum under "
                                     "parameter uncertainty), 'reproduce' (the seed's whole study, one report) or "
                                     "'params' (the defaults)")
    for command in _COMMANDS.values():
        command.add_parser(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``jaxarray`` console script; returns the exit code."""
    parser = build_parser()
    try:
        args = parser.parse_args(list(sys.argv[1:] if argv is None else argv))
    except _Exit as e:
        return e.code
    if args.command is None:
        parser.print_help(sys.stderr)
        return 2
    args.own_process = argv is None  # this process's own command line (not a Python caller): it may split the CPU
    warnings.formatwarning = _one_line_warning
    if hasattr(args, "compile_cache"):  # the commands that compile (before their first compile)
        use_compile_cache(args.compile_cache)
    try:
        if args.command == "simulate":
            return simulation.run(args, simulate)
        return _COMMANDS[args.command].run(args)
    except BrokenPipeError:  # e.g. `jaxarray params | head`
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except expected_errors() as e:  # bad input or an unusable file; anything else keeps its traceback
        print(f"error: {one_line(e)}", file=sys.stderr)
        return 2


def _one_line_warning(message, category, filename, lineno, line=None) -> str:
    return f"warning: {' '.join(str(message).split())}\n"
