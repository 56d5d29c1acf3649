"""Every option of every ``granarch`` subcommand has help text that gives its default."""

from __future__ import annotations

import argparse

import pytest

from granarch.cli.main import COMMANDS, build_parser, main


def _subparsers(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return dict(action.choices)
    raise AssertionError("the granarch parser has no subcommands")


def _documented(action: argparse.Action) -> bool:
    # argparse.SUPPRESS hides an option on purpose (CI presets); None or "" is forgotten help
    return action.help == argparse.SUPPRESS or bool(action.help and action.help.strip())


def _needs_default(action: argparse.Action) -> bool:
    """Options whose default is a value the user should know (not off, not absent)."""
    if isinstance(action, argparse._HelpAction | argparse._VersionAction):
        return False
    if action.help == argparse.SUPPRESS or action.required or not action.option_strings:
        return False
    if isinstance(action.default, list | tuple) and not action.default:
        return False  # an empty append list: nothing by default
    return action.default not in (None, False, argparse.SUPPRESS)


def _parsers():
    parser = build_parser()
    return [("granarch", parser)] + [(f"granarch {n}", p)
                                     for n, p in _subparsers(parser).items()]


def test_every_command_is_a_subparser():
    assert set(_subparsers(build_parser())) == set(COMMANDS)


@pytest.mark.parametrize("name, parser", _parsers(), ids=lambda v: v if isinstance(v, str)
                         else "")
def test_every_option_has_help(name, parser):
    missing = [a.option_strings or [a.dest] for a in parser._actions
               if not isinstance(a, argparse._SubParsersAction) and not _documented(a)]
    assert not missing, f"{name}: options without help text: {missing}"


@pytest.mark.parametrize("name, parser", _parsers(), ids=lambda v: v if isinstance(v, str)
                         else "")
def test_every_default_is_shown(name, parser):
    silent = [a.option_strings for a in parser._actions
              if _needs_default(a) and "(default" not in a.help]
    assert not silent, f"{name}: options whose help does not give the default: {silent}"


@pytest.mark.parametrize("name, parser", _parsers(), ids=lambda v: v if isinstance(v, str)
                         else "")
def test_shown_defaults_are_the_real_ones(name, parser):
    """A number written as the default in the help is the parser's default."""
    for a in parser._actions:
        if not _needs_default(a) or isinstance(a.default, str):
            continue
        shown = a.help.split("(default: ", 1)[1].split(")", 1)[0]
        value = a.default if isinstance(a.default, list) else [a.default]
        words = shown.replace(",", " ").split()
        assert [type(v)(w) for v, w in zip(value, words, strict=False)] == value, (
            name, a.option_strings, shown)


def test_criterion_choices_are_explained():
    static = _subparsers(build_parser())["static"]
    (crit,) = [a for a in static._actions if "--criterion" in a.option_strings]
    for choice in crit.choices:
        assert f"{choice} = " in crit.help


def test_output_defaults_appear_in_rendered_help(capsys):
    """``-o`` defaults are visible in ``--help``, as printed."""
    for cmd, folder in (("demo", "demo-output"), ("static", "static-output"),
                        ("export", "export"), ("figures", "figures")):
        assert main([cmd, "--help"]) == 0
        out = " ".join(capsys.readouterr().out.split())
        assert f"(default: ./{folder})" in out, cmd
