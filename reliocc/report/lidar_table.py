"""The paper's Table 1 on our world: the camera baseline beside the LiDAR reference, and the verdict on its claim.

The paper (Sec. 4.2, Table 1) finds that "camera-based models often lag behind their LiDAR-based
counterparts in terms of reliability": LiDAR models have higher PRR and lower ECE. Here the camera
baseline (``catalog.BASELINE``) and each LiDAR model of ``evaluate.lidar`` (the scan's voxelised
occupancy, ``reliocc.models.lidar``) are evaluated on the same clean val scans, so every metric gets
its bootstrap interval and every LiDAR - camera difference its *paired* interval, from the same
resampled scans (``reliocc.report.intervals.Stats``, the report's own rule: "better"/"worse" only where
the interval excludes 0). The claim's verdict per LiDAR model, over the four reliability numbers
(``RELIABILITY``: PRR_sem, ECE_sem, PRR_geo, ECE_geo; "better" = higher PRR or lower ECE):

- ``supported``: LiDAR judged better on all four;
- ``partly supported``: better on some, worse on none;
- ``mixed``: better on some, worse on others;
- ``contradicted``: worse on some, better on none;
- ``not resolved``: no difference resolved; ``missing``: a number is absent.

Block (``summary.json["lidar_table"]``; fractions, intervals as ``{value, low, high}``)::

    {"condition": "clean", "camera": "baseline", "lidar": [...], "metrics": [...PAPER_COLUMNS], "claim": str,
     "rows": {model: {metric: interval}}, "differences": {lidar: {metric: difference}},
     "verdicts": {lidar: {"verdict", "better": [...], "worse": [...], "not_resolved": [...]}},
     "missing": [...], "problems": [...]}
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

from reliocc.report.catalog import BASELINE, CLEAN, PAPER_COLUMNS, Roles
from reliocc.report.estimates import BETTER, NOT_RESOLVED, WORSE
from reliocc.report.inputs import gather_inputs
from reliocc.report.intervals import IntervalSettings, Stats
from reliocc.report.seeds import SeedPlan

RELIABILITY = ("prr_sem", "ece_sem", "prr_geo", "ece_geo")
"""The numbers the claim "LiDAR models are the more reliable" is judged on."""
CLAIM = "LiDAR models are the more reliable (higher PRR, lower ECE; Table 1 of the paper)"
SUPPORTED, PARTLY, MIXED, CONTRADICTED, MISSING = "supported", "partly supported", "mixed", "contradicted", "missing"
LABELS = {"miou": "mIoU", "prr_sem": "PRR_sem", "ece_sem": "ECE_sem", "iou": "IoU", "prr_geo": "PRR_geo",
          "ece_geo": "ECE_geo"}


def claim_verdict(verdicts: dict[str, str]) -> str:
    """The claim's verdict from the per-metric verdicts of LiDAR - camera (metric -> better/worse/not resolved/missing)."""
    if any(verdicts.get(m) not in (BETTER, WORSE, NOT_RESOLVED) for m in RELIABILITY):
        return MISSING
    better = [m for m in RELIABILITY if verdicts[m] == BETTER]
    worse = [m for m in RELIABILITY if verdicts[m] == WORSE]
    if len(better) == len(RELIABILITY):
        return SUPPORTED
    if better and worse:
        return MIXED
    if better:
        return PARTLY
    return CONTRADICTED if worse else NOT_RESOLVED


def lidar_table(metrics_dir: Path, states_dir: Path | None, *, lidar: Sequence[str], seeds: Sequence[int],
                intervals: IntervalSettings, camera: str = BASELINE, condition: str = CLEAN,
                plan: SeedPlan | None = None) -> dict:
    """The block of the module docstring from the metrics files (and per-scan states, for the intervals) of
    ``camera`` and the ``lidar`` models under ``condition``; an absent model is listed in ``missing``. ``plan``: each
    model's training seeds (default ``seeds`` for all), so the camera row is the mean of its seeds as in Table 2."""
    models = (camera, *lidar)
    if not lidar:  # no LiDAR model asked for: no table
        return {"condition": condition, "camera": camera, "lidar": [], "metrics": list(PAPER_COLUMNS), "claim": CLAIM,
                "rows": {}, "differences": {}, "verdicts": {}, "missing": [], "problems": []}
    inputs = gather_inputs(metrics_dir, (), None, Roles(online=models), None, states_dir, seeds=tuple(seeds) or (0,),
                           plan=plan,
                           conditions=(condition,))
    stats = Stats(inputs, settings=intervals)
    block: dict = {"condition": condition, "camera": camera, "lidar": list(lidar), "metrics": list(PAPER_COLUMNS),
                   "claim": CLAIM, "rows": {}, "differences": {}, "verdicts": {},
                   "missing": [m for m in models if (m, condition) not in inputs.runs]}
    for model in models:
        if (model, condition) in inputs.runs:
            block["rows"][model] = {k: stats.value((model, condition), k).as_dict() for k in PAPER_COLUMNS}
    if camera in block["missing"]:
        return {**block, "problems": stats.problems}
    for model in (m for m in lidar if m not in block["missing"]):
        differences = {k: stats.difference((model, condition), (camera, condition), k) for k in PAPER_COLUMNS}
        block["differences"][model] = {k: d.as_dict() for k, d in differences.items()}
        verdicts = {k: (d.verdict if math.isfinite(d.value) else MISSING) for k, d in differences.items()}
        block["verdicts"][model] = {
            "verdict": claim_verdict(verdicts),
            **{key: [m for m in RELIABILITY if verdicts[m] == word]
               for key, word in (("better", BETTER), ("worse", WORSE), ("not_resolved", NOT_RESOLVED))},
        }
    return {**block, "problems": stats.problems}


def _cell(entry: dict | None) -> str:
    if not entry or entry.get("value") is None:
        return "-"
    text = f"{100 * entry['value']:.2f}"
    if entry.get("low") is not None and entry.get("high") is not None:
        text += f" [{100 * entry['low']:.2f}, {100 * entry['high']:.2f}]"
    return text


def _signed(entry: dict) -> str:
    if entry.get("value") is None:
        return "-"
    text = f"{100 * entry['value']:+.2f}"
    if entry.get("low") is not None and entry.get("high") is not None:
        text += f" [{100 * entry['low']:+.2f}, {100 * entry['high']:+.2f}]"
    return f"{text} {entry['verdict']}"


def lidar_table_markdown(block: dict) -> str:
    """Table 1 in Markdown (percent, 95 % intervals in brackets): the camera row, each LiDAR row, each LiDAR -
    camera row with its verdicts, then the claim's verdict per LiDAR model; for the README (``reliocc.report.build``)."""
    metrics = block["metrics"]
    lines = ["| model | sensor | " + " | ".join(LABELS.get(m, m) for m in metrics) + " |",
             "|---|---|" + "---|" * len(metrics)]
    for model in (block["camera"], *block["lidar"]):
        if model in block["rows"]:
            sensor = "camera" if model == block["camera"] else "LiDAR"
            lines.append(f"| `{model}` | {sensor} | " + " | ".join(_cell(block["rows"][model].get(m)) for m in metrics) + " |")
    for model, differences in block["differences"].items():
        lines.append(f"| `{model}` - `{block['camera']}` | | " + " | ".join(_signed(differences[m]) for m in metrics) + " |")
    for model, verdict in block["verdicts"].items():
        lines.append("")
        lines.append(f"Claim \"{block['claim']}\", `{model}` against `{block['camera']}`: **{verdict['verdict']}** "
                     f"(better: {', '.join(verdict['better']) or 'none'}; worse: {', '.join(verdict['worse']) or 'none'}; "
                     f"not resolved: {', '.join(verdict['not_resolved']) or 'none'}).")
    return "\n".join(lines)
