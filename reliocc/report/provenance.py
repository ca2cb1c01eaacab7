"""Where the numbers come from: git revision, params and data hashes, versions, devices, wall time.

Nothing here reads the clock, so rebuilding the report from the same files on the same checkout
gives the same bytes. The tree counts as dirty when a tracked file differs from the commit,
outside the paths the pipeline itself writes (``exclude``: the reports and ``dvc.lock``).
"""

from __future__ import annotations

import hashlib
import json
import platform
import subprocess
from collections.abc import Iterable
from importlib import metadata
from pathlib import Path

from reliocc.errors import DataFormatError
from reliocc.report.inputs import ReportInputs

PACKAGES = {
    "torch": ("torch",),
    "numpy": ("numpy",),
    "opencv": ("opencv-python-headless", "opencv-python", "opencv-contrib-python"),
    "kornia": ("kornia",),
    "dvc": ("dvc",),
    "typer": ("typer",),
    "matplotlib": ("matplotlib",),
}
_CONTENT_HASH_KEYS = ("content_hash", "hash", "sha256", "manifest_hash")


def _git(repo: Path, *args: str) -> str | None:
    try:
        done = subprocess.run(
            ["git", "-C", str(repo), *args], capture_output=True, text=True, timeout=20, check=False
        )
    except (OSError, subprocess.TimeoutExpired):
        return None
    return done.stdout if done.returncode == 0 else None


def git_state(repo: Path, exclude: Iterable[str] = ()) -> dict:
    """``{"revision": sha | None, "dirty": bool | None}`` (None when not a git checkout)."""
    revision = _git(repo, "rev-parse", "HEAD")
    if revision is None:
        return {"revision": None, "dirty": None}
    specs = [f":(exclude){p}" for p in exclude]
    status = _git(repo, "status", "--porcelain", "--untracked-files=no", "--", ".", *specs)
    return {"revision": revision.strip(), "dirty": None if status is None else bool(status.strip())}


def package_versions() -> dict[str, str | None]:
    """Installed versions of the packages the results depend on (None when not installed)."""
    versions: dict[str, str | None] = {}
    for label, dists in PACKAGES.items():
        versions[label] = None
        for dist in dists:
            try:
                versions[label] = metadata.version(dist)
                break
            except metadata.PackageNotFoundError:
                continue
    return versions


def data_manifest(path: Path | None) -> dict:
    """sha256 of the dataset manifest (``path`` is the dataset folder or the manifest itself)."""
    if path is None:
        return {"path": None, "sha256": None, "content_hash": None}
    manifest = path / "manifest.json" if path.is_dir() else path
    if not manifest.is_file():
        return {"path": str(manifest), "sha256": None, "content_hash": None, "missing": True}
    blob = manifest.read_bytes()
    try:
        doc = json.loads(blob)
    except (json.JSONDecodeError, UnicodeDecodeError):
        raise DataFormatError(f"{manifest}: dataset manifest is not valid JSON") from None
    content = next((doc[k] for k in _CONTENT_HASH_KEYS if isinstance(doc, dict) and isinstance(doc.get(k), str)), None)
    return {"path": str(manifest), "sha256": hashlib.sha256(blob).hexdigest(), "content_hash": content}


def wall_time(timings: Path | None) -> dict:
    """Seconds the stages took, summed per kind (``train``, ``evaluate``, ...), from the untracked
    ``logs/timings/<kind>/<name>.json`` files the stages write; empty when there are none."""
    per_kind: dict[str, float] = {}
    if timings is not None and timings.is_dir():
        for path in sorted(timings.glob("*/*.json")):
            try:
                seconds = float(json.loads(path.read_text())["wall_time_s"])
            except (OSError, ValueError, KeyError, TypeError):
                continue
            per_kind[path.parent.name] = per_kind.get(path.parent.name, 0.0) + seconds
    return {"per_kind_s": {k: round(v, 1) for k, v in sorted(per_kind.items())}, "total_s": round(sum(per_kind.values()), 1)}


def collect_provenance(
    inputs: ReportInputs,
    *,
    repo: Path,
    params_hash: str,
    params_path: str,
    data: Path | None,
    timings: Path | None = None,
    exclude: Iterable[str] = (),
) -> dict:
    """Every provenance fact of the report, JSON-ready."""
    devices = sorted({str(r.run.get("device")) for r in inputs.runs.values() if r.run.get("device")})
    return {
        "git": git_state(repo, exclude),
        "params": {"path": params_path, "hash": params_hash},
        "data_manifest": data_manifest(data),
        "packages": package_versions(),
        "python": platform.python_version(),
        "platform": platform.platform(),
        "devices": devices,
        "wall_time": wall_time(timings),
    }
