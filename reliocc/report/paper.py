"""The paper's Table 3 (offline calibration, SemanticKITTI val) as data, so the reading compares with the
paper only by checking numbers, never by prose.

``TABLE3[framework][method][metric]``: percent as printed in the paper (VoxFormer and SGN frameworks),
method keys as ours (the frozen network is ``baseline``). Only the reliability columns are kept: the
paper's calibrators leave the accuracy of the frozen network as it is, except MetaC.
"""

from __future__ import annotations

from collections.abc import Iterable

from reliocc.report.catalog import METRICS

TABLE3: dict[str, dict[str, dict[str, float]]] = {
    "VoxFormer": {
        "baseline": {"prr_sem": 42.97, "ece_sem": 5.90, "prr_geo": 36.56, "ece_geo": 5.02},
        "temps": {"prr_sem": 43.63, "ece_sem": 2.61, "prr_geo": 33.59, "ece_geo": 2.28},
        "diris": {"prr_sem": 48.12, "ece_sem": 2.38, "prr_geo": 42.78, "ece_geo": 2.42},
        "metac": {"prr_sem": 43.06, "ece_sem": 4.11, "prr_geo": 34.80, "ece_geo": 3.67},
        "depts": {"prr_sem": 41.29, "ece_sem": 2.27, "prr_geo": 30.31, "ece_geo": 1.63},
        "reliocc_cal": {"prr_sem": 48.17, "ece_sem": 2.05, "prr_geo": 44.34, "ece_geo": 2.57},
    },
    "SGN": {
        "baseline": {"prr_sem": 44.72, "ece_sem": 5.69, "prr_geo": 39.78, "ece_geo": 4.85},
        "temps": {"prr_sem": 46.90, "ece_sem": 2.68, "prr_geo": 37.25, "ece_geo": 2.35},
        "diris": {"prr_sem": 48.20, "ece_sem": 2.61, "prr_geo": 43.04, "ece_geo": 2.51},
        "metac": {"prr_sem": 46.38, "ece_sem": 4.06, "prr_geo": 37.97, "ece_geo": 3.65},
        "depts": {"prr_sem": 45.45, "ece_sem": 2.14, "prr_geo": 34.99, "ece_geo": 1.42},
        "reliocc_cal": {"prr_sem": 47.40, "ece_sem": 2.09, "prr_geo": 43.80, "ece_geo": 2.43},
    },
}


def paper_best(metric: str, methods: Iterable[str]) -> dict[str, str]:
    """Per framework, the best of ``methods`` in the paper's Table 3 on ``metric`` (only methods it lists);
    empty when the paper lists fewer than two of them."""
    out = {}
    higher = METRICS[metric].higher_is_better
    for framework, rows in TABLE3.items():
        scored = [(m, rows[m][metric]) for m in methods if m in rows and metric in rows[m]]
        if len(scored) >= 2:
            out[framework] = (max if higher else min)(scored, key=lambda mv: mv[1])[0]
    return out
