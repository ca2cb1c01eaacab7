"""Write (or check) the code deps of every ``dvc.yaml`` stage from the project's import graph.

    python -m tools.dvc_deps            # rewrite dvc.yaml's code deps
    python -m tools.dvc_deps --check    # exit 1, naming each stage whose code deps are not what it reaches

A stage's code deps are exactly the project files its ``reliocc`` commands can execute
(``reliocc.imports``: static imports, those inside functions too, importlib targets, parent
packages), written as a folder where every file of that folder is reached and as files elsewhere;
its other deps (data) are kept as they are, first. A plugin dep written with the stage's item
(``corruptions/${item.corruption}.py``: the corruption of a ``condition@K`` stage) stands for the
plugin modules the stage reaches only through the registry's import by name (``PLUGINS``): the
registry imports the one it is asked for, so those modules are not listed one by one. A command is ``pipeline.cli`` (the root app),
its group's module and its command's module (``pipeline.cli.COMMANDS`` and the groups' ``modules``).
"""

from __future__ import annotations

import argparse
import importlib
import io
import shlex
import sys
from pathlib import Path
from typing import Any

from reliocc.imports import PACKAGES, ROOT, reached_files

CODE_ROOTS = tuple(f"{p}/" for p in PACKAGES)


def _corruption_plugins() -> set[Path]:
    from corruptions.naming import CLEAN, CORRUPTIONS

    return {ROOT / "corruptions" / f"{name}.py" for name in (CLEAN, *CORRUPTIONS)}


PLUGINS = {"corruptions/${item.corruption}.py": _corruption_plugins}
"""A templated dep -> the plugin files it stands for (each stage of the template imports exactly one of them)."""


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
    if not words or words[0] != "reliocc":
        raise ValueError(f"stage command does not run reliocc: {command!r}")
    modules = command_modules()
    entries = ["pipeline.cli"]
    for depth in (1, 2):
        key = " ".join(words[1 : 1 + depth])
        if key in modules:
            entries.append(modules[key])
    if len(entries) == 1:
        raise ValueError(f"unknown reliocc command in {command!r}")
    return entries


def commands_of(body: Any) -> list[str]:
    cmds = body["cmd"] if isinstance(body["cmd"], list) else [body["cmd"]]
    return [part.strip() for cmd in cmds for part in str(cmd).split("&&")]


def resolved_files(commands: list[str], deps: list[str]) -> set[Path]:
    """What a resolved stage (``condition@fog-strong``) must list: every file its commands reach, less the
    plugins it reaches only by name other than those its deps name (``corruptions/fog.py``)."""
    files = {f for command in commands for f in reached_files(entry_modules(command))}
    named = {ROOT / d for d in deps}
    for plugins in PLUGINS.values():
        every = plugins()
        if every & named:
            static = {f for command in commands for f in reached_files(entry_modules(command), built=False)}
            files -= every - static - named
    return files


def stage_files(body: Any) -> set[Path]:
    """Every project file the stage's commands can execute, less the plugins a templated dep stands for
    (those the stage reaches only by a built name; a plugin imported by name stays)."""
    files = {f for command in commands_of(body) for f in reached_files(entry_modules(command))}
    for dep, plugins in PLUGINS.items():
        if dep in [str(d) for d in (body.get("deps") or [])]:
            static = {f for command in commands_of(body) for f in reached_files(entry_modules(command), built=False)}
            files -= plugins() - static
    return files


def compress(files: set[Path]) -> list[str]:
    """The fewest deps covering exactly ``files``: a folder whose every ``.py`` file is in ``files``, else files."""
    out: list[str] = []

    def visit(folder: Path) -> None:
        here = sorted(p for p in folder.rglob("*.py") if "__pycache__" not in p.parts)
        if here and all(p in files for p in here):
            out.append(folder.relative_to(ROOT).as_posix())
            return
        for path in sorted(folder.iterdir()):
            if path.is_dir() and path.name != "__pycache__":
                visit(path)
            elif path.suffix == ".py" and path in files:
                out.append(path.relative_to(ROOT).as_posix())

    for package in PACKAGES:
        visit(ROOT / package)
    return out


def is_code(dep: str) -> bool:
    """A generated code dep (a templated one such as ``corruptions/${item.corruption}.py`` is kept as written)."""
    return "${" not in dep and (dep in PACKAGES or dep.startswith(CODE_ROOTS))


def _body(stage: Any) -> Any:
    return stage["do"] if "foreach" in stage else stage


def expected_deps(body: Any) -> list[str]:
    data = [str(d) for d in (body.get("deps") or []) if not is_code(str(d))]
    return data + compress(stage_files(body))


def _yaml():
    from ruamel.yaml import YAML

    yaml = YAML()
    yaml.preserve_quotes = True
    yaml.width = 4096
    yaml.indent(mapping=2, sequence=4, offset=2)
    return yaml


def differences(path: Path = ROOT / "dvc.yaml") -> dict[str, tuple[list[str], list[str]]]:
    """{stage: (its code deps, what it reaches)} for every stage whose code deps are not exactly what it reaches."""
    doc = _yaml().load(path.read_text())
    out = {}
    for name, stage in doc["stages"].items():
        body = _body(stage)
        have = [str(d) for d in (body.get("deps") or []) if is_code(str(d))]
        want = [d for d in expected_deps(body) if is_code(d)]
        if have != want:
            out[name] = (have, want)
    return out


def write(path: Path = ROOT / "dvc.yaml") -> list[str]:
    """Rewrite the code deps of every stage; returns the names of the stages changed."""
    from ruamel.yaml.comments import CommentedSeq

    yaml = _yaml()
    doc = yaml.load(path.read_text())
    changed = []
    for name, stage in doc["stages"].items():
        body = _body(stage)
        deps = expected_deps(body)
        if [str(d) for d in (body.get("deps") or [])] != deps:
            body["deps"] = CommentedSeq(deps)
            changed.append(name)
    if changed:
        buffer = io.StringIO()
        yaml.dump(doc, buffer)
        path.write_text(buffer.getvalue())
    return changed


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="only check; exit 1 when a stage's code deps are off")
    parser.add_argument("--dvc-yaml", type=Path, default=ROOT / "dvc.yaml")
    args = parser.parse_args(argv)
    if args.check:
        off = differences(args.dvc_yaml)
        for name, (have, want) in off.items():
            extra, missing = sorted(set(have) - set(want)), sorted(set(want) - set(have))
            print(f"{name}: not reached {extra or '-'}; missing {missing or '-'}", file=sys.stderr)
        if off:
            print("dvc.yaml's code deps are out of date: run `python -m tools.dvc_deps`", file=sys.stderr)
        return 1 if off else 0
    changed = write(args.dvc_yaml)
    print(f"dvc.yaml: code deps rewritten for {len(changed)} stage(s): {', '.join(changed) or 'none'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
