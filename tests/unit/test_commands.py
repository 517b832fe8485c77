"""The command line: every command is a module of orchestrator.commands that registers its parser,
and every command's --help prints (argparse formats each help text only then)."""

import pytest

from orchestrator import cli
from orchestrator.commands import COMMANDS


def _names():
    parser = cli.build_parser()
    return sorted(parser._subparsers._group_actions[0].choices)


def test_every_command_module_registers_a_parser_and_a_handler():
    for module in COMMANDS:
        assert callable(module.register) and callable(module.main), module.__name__
    assert len(_names()) == len(COMMANDS) + 1  # the external module registers libcosim and ecos


@pytest.mark.parametrize("name", _names())
def test_every_commands_help_prints(name, capsys):
    with pytest.raises(SystemExit) as exit_:
        cli.main([name, "--help"])
    assert exit_.value.code == 0
    assert "usage: python -m orchestrator " + name in capsys.readouterr().out


def test_the_top_help_lists_every_command(capsys):
    with pytest.raises(SystemExit):
        cli.main(["--help"])
    out = capsys.readouterr().out
    assert all(name in out for name in _names())


def test_a_build_says_where_the_fmus_went(tmp_path, capsys):
    """A command that builds the FMUs says into which folder (an installed package builds them into
    the user's cache, not build/fmus) and how long it took; FMUs already built are not announced."""
    import argparse

    from orchestrator.commands.options import built_fmus

    args = argparse.Namespace(fmu_dir=tmp_path / "fmus", fmi_version=2)
    assert built_fmus(args) == (tmp_path / "fmus").resolve()
    assert f"built 7 FMUs (FMI 2.0) into {(tmp_path / 'fmus').resolve()} in " in capsys.readouterr().err
    built_fmus(args)
    assert "built" not in capsys.readouterr().err
