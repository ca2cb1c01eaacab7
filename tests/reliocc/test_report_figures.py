"""Each figure shows what its data says (checked on the data it plots and on the drawn Figure's artists),
writes a byte-stable PNG, or nothing (None) when its inputs are absent."""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pytest
from matplotlib.patches import Rectangle

from reliocc.classes import CLASS_NAMES, IGNORE
from reliocc.report.catalog import model_colour
from reliocc.report.figures import calibration, maps, robustness, training
from reliocc.report.figures.maps import _paired_indices, select_rows
from reliocc.report.inputs import ReportInputs, RunRecord, SampleSet, gather_inputs, read_samples
from tests.reliocc.report_specimen import (
    SPECIMEN_ROLES,
    specimen_metrics,
    write_specimen_runs,
    write_specimen_samples,
    write_specimen_train_log,
)

PNG = b"\x89PNG\r\n\x1a\n"


def sample_set(names: list[str], rng: np.random.Generator, labels: np.ndarray | None = None) -> SampleSet:
    labels = rng.integers(0, 3, (len(names), 8, 8, 2)).astype(np.uint8) if labels is None else labels
    return SampleSet(labels=labels, pred=labels.copy(), confidence=np.ones(labels.shape, np.float32), sigma=None,
                     names=names, path=Path("x.npz"))


def specimen_inputs(models, conditions, seed=0) -> ReportInputs:
    rng = np.random.default_rng(seed)
    inputs = ReportInputs(roles=SPECIMEN_ROLES)
    for model in models:
        for condition in conditions:
            metrics = specimen_metrics(rng, strength=1.0 if condition == "clean" else 0.8)
            inputs.runs[(model, condition)] = RunRecord(model=model, condition=condition, metrics=metrics, run={},
                                                        path=Path("x.json"))
    return inputs


def bars(ax) -> list[Rectangle]:
    return [p for p in ax.patches if isinstance(p, Rectangle)]


def test_no_inputs_no_figures(tmp_path: Path) -> None:
    empty = ReportInputs()
    assert robustness.robustness_figure(empty, "sem", tmp_path / "a.png", dpi=30) is None
    assert calibration.reliability_figure(empty, tmp_path / "b.png", dpi=30) is None
    assert calibration.rejection_figure(empty, tmp_path / "c.png", dpi=30) is None
    assert maps.error_uncertainty_figure({}, tmp_path / "d.png", dpi=30, max_samples=2) is None
    assert training.training_figure({}, tmp_path / "e.png", dpi=30, title="t") is None
    assert list(tmp_path.iterdir()) == []


def test_clean_only_has_no_robustness_figure(tmp_path: Path) -> None:
    write_specimen_runs(tmp_path / "m", ["baseline"], ["clean"], np.random.default_rng(0))
    inputs = gather_inputs(tmp_path / "m")
    assert robustness.robustness_figure(inputs, "geo", tmp_path / "a.png", dpi=30) is None
    assert calibration.reliability_figure(inputs, tmp_path / "b.png", dpi=30).read_bytes()[:8] == PNG


def test_robustness_plots_changes_from_clean_and_the_priors_offset() -> None:
    inputs = specimen_inputs(["baseline", "reliocc"], ("clean", "fog-weak", "fog-strong", "rain-strong"))
    inputs.runs.update(specimen_inputs(["prior"], ("clean",), seed=1).runs)
    base_miou = inputs.runs[("baseline", "clean")].value("miou")
    inputs.runs[("prior", "clean")].metrics["miou"] = base_miou - 0.004
    inputs.runs[("reliocc", "clean")].metrics["miou"] = base_miou + 0.002  # both prior lines inside the mIoU panel
    panels = robustness.robustness_data(inputs, "sem")
    assert [p.metric for p in panels] == ["miou", "prr_sem", "ece_sem"]
    miou = panels[0]
    assert miou.conditions == ("fog-weak", "fog-strong", "rain-strong")  # clean is the zero line
    for model in ("baseline", "reliocc"):
        clean = inputs.runs[(model, "clean")].value("miou")
        expected = [100 * (inputs.runs[(model, c)].value("miou") - clean) for c in miou.conditions]
        assert miou.deltas[model] == pytest.approx(expected)
        assert miou.prior_offsets[model] == pytest.approx(100 * (inputs.runs[("prior", "clean")].value("miou") - clean))
    fig = robustness.draw_robustness(panels, "sem")
    try:
        axes = [ax for ax in fig.axes if ax.get_title()]
        assert len(axes) == 3 and axes[0].get_title().startswith("ΔmIoU")
        heights = [r.get_height() for r in bars(axes[0])]
        assert heights == pytest.approx([*miou.deltas["baseline"], *miou.deltas["reliocc"]])
        dashed = {round(line.get_ydata()[0], 6) for line in axes[0].lines if line.get_linestyle() == "--"}
        assert dashed == {round(v, 6) for v in miou.prior_offsets.values()}  # -0.4 pp: inside the panel
        assert set(fig.legends[0].get_texts()[i].get_text() for i in range(2)) == {"Baseline", "ReliOcc"}
    finally:
        plt.close(fig)


def test_a_far_prior_is_an_arrow_so_small_changes_stay_visible() -> None:
    panel = robustness.RobustnessPanel(metric="miou", conditions=("fog-weak", "fog-strong"),
                                       deltas={"baseline": (-0.3, -0.8)}, prior_offsets={"baseline": -40.0})
    fig = robustness.draw_robustness([panel], "sem")
    try:
        ax = fig.axes[0]
        low, high = ax.get_ylim()
        assert -40.0 < low < -0.8 and high > 0 and high - low < 3  # a 1 pp panel, not a 40 pp one
        assert "prior -40.0 pp ↓" in [t.get_text() for t in ax.texts]
        assert not [line for line in ax.lines if line.get_linestyle() == "--"]
    finally:
        plt.close(fig)


def test_rejection_curves_overlay_the_models_per_view() -> None:
    inputs = specimen_inputs(["baseline", "reliocc", "reliocc_cal"], ("clean",))
    curves = calibration.rejection_data(inputs)
    assert [(c.view, c.model) for c in curves][:3] == [("sem", "baseline"), ("sem", "reliocc"), ("sem", "reliocc_cal")]
    fig = calibration.draw_rejection(curves)
    try:
        axes = [ax for ax in fig.axes if ax.get_title()]
        assert [ax.get_title() for ax in axes] == ["semantic", "semantic, GT-occupied voxels", "geometric"]
        sem = axes[0]
        assert len(sem.lines) == 3 * 3  # per model: random, oracle, model
        solid = [line for line in sem.lines if line.get_linestyle() == "-"]
        assert [line.get_color() for line in solid] == [model_colour(m) for m in ("baseline", "reliocc", "reliocc_cal")]
        curve = next(c for c in curves if c.view == "sem" and c.model == "reliocc")
        assert solid[1].get_ydata() == pytest.approx(curve.model_curve)
        labels = [t.get_text() for t in sem.get_legend().get_texts()]
        assert labels[1] == f"ReliOcc: PRR {100 * inputs.runs[('reliocc', 'clean')].value('prr_sem'):.2f} %"
    finally:
        plt.close(fig)


def test_reliability_diagrams_show_the_voxels_per_bin() -> None:
    inputs = specimen_inputs(["baseline", "reliocc"], ("clean",))
    panels = calibration.reliability_data(inputs)
    assert len(panels) == 2 * 3
    fig = calibration.draw_reliability(panels)
    try:
        assert len(fig.axes) == 2 * 3 * 2  # per model and view: the diagram and its count histogram
        histograms = [ax for ax in fig.axes if ax.get_ylabel() == "voxels (log)"]
        assert len(histograms) == 6 and all(ax.get_yscale() == "log" for ax in histograms)
        panel = next(p for p in panels if p.model == "baseline" and p.view == "sem")
        raw = inputs.runs[("baseline", "clean")].metrics["reliability"]["sem"]["count"]
        assert panel.count.tolist() == [c for c in raw if c > 0]
        assert [r.get_height() for r in bars(histograms[0])] == pytest.approx(panel.count)
        assert "ECE = " in fig.axes[0].get_title()
    finally:
        plt.close(fig)


def test_training_figure_adds_val_panels_only_where_val_ran(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    write_specimen_train_log(tmp_path / "t" / "baseline.csv", ["ce"], 3, rng)
    write_specimen_train_log(tmp_path / "t" / "dul.csv", ["ce", "kl"], 3, rng, val=False)
    logs = gather_inputs(None, [tmp_path / "t"]).train_logs
    panels = training.training_data(logs)
    assert [p.column for p in panels] == ["loss", "ce", "kl", "val_iou", "val_miou"]
    val = panels[3]
    assert list(val.curves) == ["baseline"]  # dul's val columns are empty (val_every: 0): no line
    assert val.curves["baseline"][1] == pytest.approx(logs["baseline"].columns["val_iou"])
    fig = training.draw_training(panels, "curves")
    try:
        axes = [ax for ax in fig.axes if ax.get_visible() and ax.get_title()]
        assert [ax.get_title() for ax in axes][-2:] == ["val IoU (clean val, ↑)", "val mIoU (clean val, ↑)"]
        assert axes[-2].lines[0].get_ydata() == pytest.approx(100 * logs["baseline"].columns["val_iou"])
    finally:
        plt.close(fig)
    none = training.training_data({"dul": logs["dul"]})
    assert [p.column for p in none] == ["loss", "ce", "kl"]
    path = training.training_figure(logs, tmp_path / "train.png", dpi=30, title="curves")
    assert path.read_bytes()[:8] == PNG


def test_samples_are_paired_by_frame_name() -> None:
    rng = np.random.default_rng(0)
    a = sample_set(["08/000000", "08/000005", "08/000010"], rng)
    b = sample_set(["08/000010", "08/000000"], rng)
    assert _paired_indices([a, b]) == [(0, 1), (2, 0)]
    c = sample_set(["sample 0", "sample 1"], rng)
    assert _paired_indices([a, c]) == [(0, 0), (1, 1)]  # nothing shared: by position


def test_map_rows_are_the_frames_that_differ_most() -> None:
    rng = np.random.default_rng(0)
    base = rng.integers(0, 3, (8, 8, 2)).astype(np.uint8)
    near = base.copy()
    near[0, 0, 0] = (near[0, 0, 0] + 1) % 3  # one voxel changed: a consecutive frame
    other = (base + 1) % 3  # every voxel changed
    labels = np.stack([base, near, other, near])
    same_street = sample_set(["08/000000", "08/000005", "08/000010", "08/000015"], rng, labels)
    assert select_rows([same_street], 2) == [(0,), (2,)]
    streets = sample_set(["08/000000", "08/000005", "13/000000", "08/000015"], rng, np.stack([base, other, near, base]))
    assert select_rows([streets], 2) == [(1,), (2,)]  # another street, and the one most unlike it
    assert select_rows([same_street], 1) == [(0,)] and len(select_rows([same_street], 9)) == 4


def test_error_maps_have_a_class_legend_and_distinct_rows(tmp_path: Path) -> None:
    rng = np.random.default_rng(3)
    write_specimen_samples(tmp_path / "b.npz", rng, count=3, shape=(16, 16, 4), sequences=["08", "08", "13"])
    write_specimen_samples(tmp_path / "r.npz", rng, count=3, shape=(16, 16, 4), with_sigma=True,
                           sequences=["08", "08", "13"])
    samples = {"baseline": read_samples(tmp_path / "b.npz"), "reliocc": read_samples(tmp_path / "r.npz")}
    fig = maps.draw_error_maps(samples, max_samples=2)
    try:
        titles = [ax.get_title() for ax in fig.axes if ax.get_title().startswith("ground truth")]
        assert len(titles) == 2 and titles[1].endswith("13/000010")  # the other street is one of the two rows
        assert len([ax for ax in fig.axes if ax.get_title()]) == 2 * (1 + 2 + 3)  # gt, 2 + 3 (sigma) model panels
        legend = [t.get_text() for t in fig.legends[0].get_texts()]
        labels = samples["baseline"].labels
        shown = {int(c) for c in np.unique(labels) if c not in (0, IGNORE)}
        assert legend[:-2] == [CLASS_NAMES[c] for c in sorted(shown)]
        assert legend[-2:] == ["empty column", "no valid voxel"]
    finally:
        plt.close(fig)


def test_pngs_are_byte_stable(tmp_path: Path) -> None:
    inputs = specimen_inputs(["baseline", "reliocc"], ("clean", "fog-strong"))
    first = robustness.robustness_figure(inputs, "sem", tmp_path / "a.png", dpi=30).read_bytes()
    second = robustness.robustness_figure(inputs, "sem", tmp_path / "b.png", dpi=30).read_bytes()
    assert first == second and first[:8] == PNG
