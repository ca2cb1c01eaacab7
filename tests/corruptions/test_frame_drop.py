"""Frame drop: the recorded pattern is what the frames show; rates; stale frames; window independence."""

from __future__ import annotations

import math

import numpy as np
import pytest

import corruptions
from corruptions.errors import BadImage
from tests.corruptions.conftest import level


def distinct_frames(n: int, h: int = 6, w: int = 7) -> np.ndarray:
    """Frames whose every pixel is 1 + index (never black, each frame recognisable)."""
    return np.stack([np.full((h, w, 3), 1 + i, np.uint8) for i in range(n)])


def table(probability: float, mode: str) -> corruptions.FrameDropSeverity:
    return corruptions.FrameDropSeverity(probability=probability, mode=mode)


@pytest.mark.parametrize("severity", ["weak", "strong"])
def test_pattern_matches_the_frames(severity) -> None:
    name, sev, tab = level(f"frame_drop-{severity}")
    frames = distinct_frames(30)
    out, record = corruptions.corrupt(frames, name, sev, tab, seed=0, sequence="08")
    for i, lost in enumerate(record.dropped()):
        if lost:
            assert not out[i].any()  # black
        else:
            assert np.array_equal(out[i], frames[i])
    assert record.to_json()["dropped"] == list(record.dropped())


@pytest.mark.parametrize("condition", ["frame_drop-weak", "frame_drop-strong"])
def test_loss_rate_matches_the_probability(condition) -> None:
    """Over 3000 frames the lost fraction is within 4 binomial standard deviations of p."""
    name, sev, tab = level(condition)
    n = 3000
    record = corruptions.sample(name, sev, tab, seed=0, sequence="08", frames=list(range(n)))
    lost = sum(record.dropped())
    p = tab.probability
    assert abs(lost / n - p) < 4 * math.sqrt(p * (1 - p) / n)


def test_stale_repeats_the_last_kept_frame_of_the_sequence() -> None:
    frames = distinct_frames(40)
    tab = table(0.5, "stale")
    out, record = corruptions.corrupt(frames, "frame_drop", "half", tab, seed=0, sequence="08")
    lost = record.dropped()
    assert any(lost) and not all(lost)
    for i in range(40):
        if not lost[i]:
            assert np.array_equal(out[i], frames[i])
            continue
        kept_before = [j for j in range(i) if not lost[j]]
        expected = frames[kept_before[-1]] if kept_before else np.zeros_like(frames[i])
        assert np.array_equal(out[i], expected), i
        assert record.frame_params[i].source == (kept_before[-1] if kept_before else None)


def test_stale_window_needing_an_earlier_frame_is_an_error() -> None:
    tab = table(0.5, "stale")
    whole = corruptions.sample("frame_drop", "half", tab, seed=0, sequence="08", frames=list(range(40)))
    i = next(i for i, p in enumerate(whole.frame_params) if p.dropped and p.source is not None)
    record = corruptions.sample("frame_drop", "half", tab, seed=0, sequence="08", frames=[i])
    assert record.frame_params[0] == whole.frame_params[i]  # same draw in any window
    with pytest.raises(BadImage, match=f"repeats frame {whole.frame_params[i].source}"):
        corruptions.apply(distinct_frames(1), record)


@pytest.mark.parametrize("probability", [0.0, 1.0])
def test_extreme_probabilities(probability) -> None:
    frames = distinct_frames(5)
    out, record = corruptions.corrupt(frames, "frame_drop", "x", table(probability, "black"), seed=0, sequence="s")
    assert record.dropped() == (probability == 1.0,) * 5
    assert np.array_equal(out, frames if probability == 0.0 else np.zeros_like(frames))
