"""``twin completion SHELL``: the shell completion script of every command and
option (shtab, from the argparse parser itself, so it never drifts from it)."""

from __future__ import annotations

import argparse

SHELLS = ("bash", "zsh", "tcsh")


def cmd_completion(args: argparse.Namespace) -> int:
    import shtab

    print(shtab.complete(args.root_parser, shell=args.shell))
    return 0


def add_parsers(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "completion",
        help="print the shell's completion script (bash: "
        "`twin completion bash > ~/.local/share/bash-completion/completions/twin`)",
    )
    p.add_argument("shell", choices=SHELLS, help="the shell")
    p.set_defaults(func=cmd_completion)
