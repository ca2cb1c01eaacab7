"""``dvc.yaml`` code deps are exactly what each stage reaches, the layers are strict, and every benchmark imports.

The code deps are written by ``python -m tools.dvc_deps`` from the project's static import graph
(``reliocc.imports``: every ``import`` statement, those inside functions too, importlib targets, the
parent packages that run first): a stage lists every project file its command can execute (so
``dvc repro`` never skips a stage whose code changed) and nothing else (so an edit elsewhere re-runs
nothing). ``tools.layers`` measures file circles, package loops and arrows into the command line.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

from reliocc.imports import ROOT, direct_imports, reached_files
from tools.dvc_deps import command_modules, compress, differences, entry_modules, resolved_files
from tools.layers import measures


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


def test_code_deps_are_exactly_what_each_stage_reaches() -> None:
    off = differences()
    assert not off, f"run `python -m tools.dvc_deps`: {sorted(off)} list code they do not reach or miss code they do"


@pytest.mark.parametrize(("stage", "commands", "deps"), STAGES, ids=[s[0] for s in STAGES])
def test_every_resolved_stage_covers_what_its_commands_import(stage: str, commands: list[str], deps: list[str]) -> None:
    missing = uncovered(resolved_files(commands, deps), deps)
    assert not missing, f"stage {stage}: imports files its deps do not list: {', '.join(missing)}"


def test_a_condition_stage_depends_on_its_own_corruption_only() -> None:
    deps = {s: d for s, _, d in STAGES}
    fog = [s for s in deps if s.startswith("condition@fog-")]
    assert fog and all("corruptions/fog.py" in deps[s] and "corruptions/rain.py" not in deps[s] for s in fog)
    assert all("corruptions/fog.py" not in deps[s] for s in deps if s.startswith(("condition@rain-", "evaluate@", "train@")))
    assert "corruptions/fog.py" in {f for f in map(str, deps["report"])} or "corruptions" in deps["report"]


def test_a_removed_dep_is_caught_and_an_extra_one_too() -> None:
    stage, commands, deps = next(s for s in STAGES if s[0].startswith("train@"))
    files = {f for cmd in commands for f in reached_files(entry_modules(cmd))}
    assert not uncovered(files, deps)
    narrowed = [d for d in deps if not d.startswith("reliocc/models")]
    assert any(f.startswith("reliocc/models/") for f in uncovered(files, narrowed))
    assert "reliocc/report" not in compress(files) and not any(d.startswith("reliocc/calibration") for d in deps)


def test_compress_writes_a_folder_only_when_every_file_of_it_is_reached() -> None:
    every = {p for p in (ROOT / "reliocc" / "stereo").rglob("*.py")}
    assert compress(every) == ["reliocc/stereo"]
    assert "reliocc/stereo" not in compress(every - {ROOT / "reliocc" / "stereo" / "preview.py"})


def test_layers_have_no_circles_loops_or_arrows_into_the_command_line() -> None:
    found = measures()
    assert all(not v for v in found.values()), {k: v[:3] for k, v in found.items() if v}


def test_no_command_module_imports_another() -> None:
    commands = set(command_modules().values())
    for module in commands:
        others = sorted(direct_imports(module) & (commands - {module}))
        assert not others, f"{module} imports the command module(s) {others}: move the shared code to the library"


def test_the_graph_sees_imports_inside_functions_and_importlib_targets(tmp_path: Path) -> None:
    assert "reliocc.engine.training" in direct_imports("pipeline.train")  # inside the command function only
    package = tmp_path / "pkg"
    (package / "plugins").mkdir(parents=True)
    for name in ("__init__.py", "plugins/__init__.py", "plugins/a.py", "plugins/b.py", "other.py"):
        (package / name).write_text("")
    (package / "loader.py").write_text("import importlib\n"
                                       "def load(name):\n    return importlib.import_module(f'pkg.plugins.{name}')\n"
                                       "def other():\n    return importlib.import_module('pkg.other')\n")
    found = direct_imports("pkg.loader", tmp_path, ("pkg",))
    assert {"pkg.plugins", "pkg.plugins.a", "pkg.plugins.b", "pkg.other"} <= found


@pytest.mark.parametrize("path", sorted((ROOT / "benchmarks").glob("*.py")), ids=lambda p: p.name)
def test_every_benchmark_imports(path: Path) -> None:
    spec = importlib.util.spec_from_file_location(f"benchmarks_{path.stem}", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)  # top level only: the benchmarks run under `if __name__ == "__main__"`
