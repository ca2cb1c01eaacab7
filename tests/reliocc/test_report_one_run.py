"""The report reads exactly the heads and conditions of the params, refuses metrics of another run, and
shows a hand-written reading only under the numbers it reads."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from reliocc.atomic import write_json
from reliocc.errors import DataFormatError
from tests.params_sections import committed_text
from tests.reliocc.report_specimen import specimen_metrics
from tests.reliocc.test_report_build import build, write_tree

TINY = "sha256:" + "1" * 64
DEFAULT = "sha256:" + "2" * 64


def stale(root: Path, model: str, condition: str, *, fingerprint: str = DEFAULT, scans: int = 36) -> Path:
    """A metrics file as another profile's run left it (``persist: true`` keeps such files on disk)."""
    path = root / "metrics" / condition / f"{model}.json"
    write_json(path, {"model": model, "condition": condition, "metrics": specimen_metrics(np.random.default_rng(1)),
                      "run": {"num_samples": scans, "data_fingerprint": fingerprint}})
    return path


def stamp(root: Path, fingerprint: str) -> None:
    """Give every metrics file of the tree the data fingerprint evaluation records."""
    for path in (root / "metrics").rglob("*.json"):
        doc = json.loads(path.read_text())
        doc["run"]["data_fingerprint"] = fingerprint
        write_json(path, doc)


def test_files_of_heads_and_conditions_the_params_do_not_name_are_not_read(tmp_path: Path) -> None:
    tree = write_tree(tmp_path)
    stamp(tmp_path, TINY)
    stale(tmp_path, "baseline", "fog-weak")  # a condition of the default profile, not of this one
    stale(tmp_path, "hau", "clean")  # a head of the default profile
    result = build(tree, tmp_path / "out")
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert "fog-weak" not in json.dumps(summary["conditions"]) and "hau" not in summary["models"]
    assert "fog-weak" not in (tmp_path / "out" / "README.md").read_text()
    assert result.num_runs == 6


def test_seed_folders_and_variants_the_params_do_not_ask_for_are_not_read(tmp_path: Path) -> None:
    tree = write_tree(tmp_path)
    stamp(tmp_path, TINY)
    flat = tmp_path / "metrics" / "clean" / "baseline.json"
    (flat.parent / "seed0").mkdir()
    flat.rename(flat.parent / "seed0" / "baseline.json")  # this run's seed 0
    stale(tmp_path, "baseline", "clean").rename(flat.parent / "seed1.json")  # the default profile's seed 1 of baseline
    (flat.parent / "seed1").mkdir()
    (flat.parent / "seed1.json").rename(flat.parent / "seed1" / "baseline.json")
    stale(tmp_path, "baseline", "fog-strong@clean-stereo")  # an attribution run the params do not ask for
    result = build(tree, tmp_path / "out")  # one seed asked for: the files of another dataset are not read
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert result.num_runs == 6 and "seed1" not in json.dumps(summary["provenance"])
    with pytest.raises(DataFormatError, match="seed1/baseline.json"):  # asked for, it is read and refused
        build(tree, tmp_path / "out2", extra_seeds=(1,), extra_seed_models=("baseline",))
    with pytest.raises(DataFormatError, match="fog-strong@clean-stereo"):  # asked for, it is read and refused
        build(tree, tmp_path / "out3", attribution_models=("baseline",), attribution_conditions=("fog-strong",))


def test_a_metrics_file_of_another_dataset_is_refused_naming_it(tmp_path: Path) -> None:
    tree = write_tree(tmp_path)
    stamp(tmp_path, TINY)
    odd = stale(tmp_path, "reliocc", "fog-strong", fingerprint=DEFAULT, scans=4)
    with pytest.raises(DataFormatError, match="different runs") as caught:
        build(tree, tmp_path / "out")
    assert str(odd) in str(caught.value)
    assert not (tmp_path / "out").exists()


def test_a_different_scan_count_is_refused(tmp_path: Path) -> None:
    tree = write_tree(tmp_path)
    stamp(tmp_path, TINY)
    stale(tmp_path, "reliocc", "fog-strong", fingerprint=TINY, scans=36)  # the specimen runs count 4 scans
    with pytest.raises(DataFormatError, match="num_samples"):
        build(tree, tmp_path / "out")


def test_metrics_of_another_dataset_than_data_are_refused(tmp_path: Path) -> None:
    tree = write_tree(tmp_path)
    stamp(tmp_path, TINY)
    data = tmp_path / "dataset"
    write_json(data / "manifest.json", {"format": "semantickitti", "splits": {}, "content_hash": DEFAULT})
    with pytest.raises(DataFormatError, match="--data"):
        build(tree, tmp_path / "out", data=data)


def test_the_reading_is_shown_only_under_the_run_it_reads(tmp_path: Path) -> None:
    from reliocc.report.build import read_notes

    notes = tmp_path / "reading.md"
    notes.write_text(f"<!-- reading of the run on data {DEFAULT} -->\nThe baseline is better.\n")
    assert read_notes(notes, DEFAULT) == ("The baseline is better.\n", None)
    text, why = read_notes(notes, TINY)
    assert text is None and "left out" in why and DEFAULT[:19] in why
    notes.write_text("No run named.\n")
    assert read_notes(notes, DEFAULT)[0] is None


def test_the_committed_reading_names_the_committed_run() -> None:
    from reliocc.report.build import NOTES_FOR

    root = Path(__file__).resolve().parents[2]
    match = NOTES_FOR.search((root / "docs" / "reading.md").read_text())
    summary = json.loads(committed_text("reports/summary.json"))  # the committed run's, not a local tiny run's
    assert match is not None and match.group(1) == summary["provenance"]["data_manifest"]["content_hash"]
