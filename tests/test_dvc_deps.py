"""``dvc.yaml`` deps are true: every project file a stage's command can import is under one of its deps,
the project's modules import each other without a cycle, and no command module imports another.

The import graph is static (every ``import`` statement, those inside functions too, plus the
parent packages that run first), so it over-approximates what a run executes: a stage whose
code changed can never be skipped by ``dvc repro``.
"""

from __future__ import annotations

import importlib
import shlex
from pathlib import Path

import pytest

from tests.import_graph import ROOT, all_modules, direct_imports, find_cycle, reached_files


def command_modules() -> dict[str, str]:
    """``reliocc`` command path (``train``, ``evaluate model``) -> the module implementing it."""
    from pipeline.cli import COMMANDS

    found = {}
    for name, module in COMMANDS.items():
        group = getattr(importlib.import_module(module).app.info, "cls", None)
        for sub, submodule in (getattr(group, "modules", None) or {}).items():
            found[f"{name} {sub}"] = submodule
        found[name] = module
    return found


def entry_modules(command: str) -> list[str]:
    """The modules ``reliocc ARGS`` imports: the root app, its group, the command."""
    words = shlex.split(command)
    assert words[0] == "reliocc", f"stage command does not run reliocc: {command!r}"
    modules = command_modules()
    entries = ["pipeline.cli"]
    for depth in (1, 2):
        key = " ".join(words[1 : 1 + depth])
        if key in modules:
            entries.append(modules[key])
    assert len(entries) > 1, f"unknown reliocc command in {command!r}"
    return entries


def resolved_stages() -> list[tuple[str, list[str], list[str]]]:
    """(stage name, its commands, its dep paths) of every stage after DVC resolves foreach/matrix."""
    from dvc.repo import Repo

    with Repo(str(ROOT)) as repo:
        stages = []
        for stage in repo.index.stages:
            cmds = stage.cmd if isinstance(stage.cmd, list) else [stage.cmd]
            commands = [part.strip() for cmd in cmds for part in cmd.split("&&")]
            stages.append((stage.addressing, commands, [str(d.def_path) for d in stage.deps]))
    return stages


def uncovered(files: set[Path], deps: list[str]) -> list[str]:
    """Files (relative to the repo) that are under none of ``deps``."""
    roots = [ROOT / d for d in deps]
    return sorted(str(f.relative_to(ROOT)) for f in files if not any(f == r or r in f.parents for r in roots))


STAGES = resolved_stages()


@pytest.mark.parametrize(("stage", "commands", "deps"), STAGES, ids=[s[0] for s in STAGES])
def test_stage_deps_cover_every_file_its_commands_import(stage: str, commands: list[str], deps: list[str]) -> None:
    missing = sorted({f for cmd in commands for f in uncovered(reached_files(entry_modules(cmd)), deps)})
    assert not missing, f"stage {stage}: imports files its deps do not list: {', '.join(missing)}"


def test_a_removed_dep_is_caught() -> None:
    stage, commands, deps = next(s for s in STAGES if s[0].startswith("train@"))
    files = {f for cmd in commands for f in reached_files(entry_modules(cmd))}
    assert not uncovered(files, deps)
    narrowed = [d for d in deps if d != "reliocc/models"]
    assert any(f.startswith("reliocc/models/") for f in uncovered(files, narrowed))


def test_modules_import_each_other_without_a_cycle() -> None:
    assert find_cycle(all_modules()) is None, f"import cycle: {' -> '.join(find_cycle(all_modules()) or [])}"


def test_no_command_module_imports_another() -> None:
    commands = set(command_modules().values())
    for module in commands:
        others = sorted(direct_imports(module) & (commands - {module}))
        assert not others, f"{module} imports the command module(s) {others}: move the shared code to the library"


def test_the_graph_sees_imports_inside_functions() -> None:
    # pipeline.train imports reliocc.engine.training inside its command function only
    assert "reliocc.engine.training" in direct_imports("pipeline.train")
