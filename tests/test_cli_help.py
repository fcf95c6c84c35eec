"""``placement SUBCOMMAND --help``: every flag has a one-line help that states its default."""

from __future__ import annotations

import argparse
import contextlib
import io

import pytest

from placement.studies.cli import build_parser, main


def _subparsers(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    """Each subcommand's parser once (an alias maps to the same object)."""
    # argparse has no public listing of a parser's actions; ``_actions`` is its stable one
    (sub,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    seen: dict[int, str] = {}
    for name, p in sub.choices.items():
        seen.setdefault(id(p), name)
    return {name: sub.choices[name] for name in seen.values()}


def _switch_default_text(action: argparse.Action) -> str | None:
    """What a switch's help must say about its default (``off`` unless given)."""
    if isinstance(action, argparse._StoreTrueAction):
        return "default: off"
    if isinstance(action, argparse._StoreFalseAction):
        return "default: on"
    return None


def help_problems(parser: argparse.ArgumentParser) -> list[str]:
    """Every flag of every subcommand without a one-line help stating its default."""
    problems = []
    for name, sub in _subparsers(parser).items():
        for action in sub._actions:
            if isinstance(action, argparse._HelpAction):
                continue
            what = f"placement {name} {'/'.join(action.option_strings) or action.dest}"
            text = action.help
            if not text or text == argparse.SUPPRESS:
                problems.append(f"{what}: no help")
                continue
            if "\n" in text:
                problems.append(f"{what}: help is not one line")
            if action.option_strings and action.required and "required" not in text:
                problems.append(f"{what}: required, but the help does not say so")
            switch = _switch_default_text(action)
            if switch is not None:
                if switch not in text:
                    problems.append(f"{what}: a switch whose help lacks {switch!r}")
            elif action.default is not None and "%(default)s" not in text:
                problems.append(f"{what}: default {action.default!r} missing from the help")
    return problems


def test_every_flag_of_every_subcommand_has_help_with_its_default():
    assert help_problems(build_parser()) == []


def test_the_check_catches_a_flag_without_help_and_a_hidden_default():
    parser = argparse.ArgumentParser(prog="placement")
    sub = parser.add_subparsers()
    s = sub.add_parser("demo")
    s.add_argument("--bare", type=int)
    s.add_argument("--level", type=int, default=3, help="a level, cells")
    s.add_argument("--loud", action="store_true", help="be loud")
    s.add_argument("--fine", type=int, default=3, help="a level, cells (default: %(default)s)")
    s.add_argument("--must", required=True, help="something")
    got = help_problems(parser)
    assert len(got) == 4
    assert any("--bare: no help" in g for g in got)
    assert any("--level: default 3 missing" in g for g in got)
    assert any("--loud: a switch" in g for g in got)
    assert any("--must: required" in g for g in got)
    assert not any("--fine" in g for g in got)


def _help(argv) -> str:
    out = io.StringIO()
    with contextlib.redirect_stdout(out), pytest.raises(SystemExit) as info:
        main(argv)
    assert info.value.code == 0
    return out.getvalue()


@pytest.mark.parametrize("sub", sorted(_subparsers(build_parser())))
def test_subcommand_help_renders_every_flag_with_its_expanded_default(sub):
    text = _help([sub, "--help"])
    parser = _subparsers(build_parser())[sub]
    assert "%(" not in text  # every default was expanded by argparse
    for action in parser._actions:
        for flag in action.option_strings:
            assert flag in text, flag
        if action.default is not None and not isinstance(action.default, bool):
            if not isinstance(action, argparse._HelpAction):
                assert f"default: {action.default}" in " ".join(text.split())


def test_optimise_help_names_units_and_the_scenario_fallbacks():
    text = " ".join(_help(["optimise", "--help"]).split())
    for needle in (
        "objective evaluations, >= 1",
        "random seed (default: 0)",
        "(default: placement.count)",
        "(default: placement.stride)",
        "(default: placement.headings)",
        "(default: placement.mount)",
        "units of J",
        "wall-clock limit, seconds",
    ):
        assert needle in text, needle
