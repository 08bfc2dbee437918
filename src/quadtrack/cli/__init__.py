"""The ``quadtrack`` command line: one module per command, each thin (parse, validate, call
``experiments``); :mod:`quadtrack.cli.main` lists them and maps errors to exit statuses."""

from quadtrack.cli.main import build_parser, main

__all__ = ["build_parser", "main"]
