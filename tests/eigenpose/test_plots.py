import numpy as np
import pytest

from eigenpose import plots
from eigenpose.model import EigenposeModel
from eigenpose.segmentation import SegmentationParameters, segment
from eigenpose.subspace import ActionSubspace


@pytest.fixture
def fitted(clip):
    model = EigenposeModel.fit(clip)
    return model, ActionSubspace.fit(model, model.to_eigenposes(clip.q[100:180], 3))


def _is_png(path) -> bool:
    return path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and path.stat().st_size > 5000


def test_every_figure_is_written(tmp_path, clip, fitted):
    model, subspace = fitted
    written = [
        plots.plot_accuracy({"clip": (model, clip), "no rms": (model, None)}, tmp_path / "a.png"),
        plots.plot_loop(model, clip.q, tmp_path / "l.png", poses=4, cycle=(100, 180)),
        plots.plot_embedding(subspace, tmp_path / "e.png"),
        plots.plot_scales(subspace, tmp_path / "s.png"),
    ]
    assert all(_is_png(p) for p in written)
    assert not list(tmp_path.glob(".*.tmp"))  # atomic writes leave no temporaries


def test_segmentation_figure(tmp_path, periodic_clip):
    data = np.vstack([periodic_clip(200, seed=1), periodic_clip(200, period=0.5, seed=2)])
    result = segment(data, SegmentationParameters(n=20, max_iter=40))
    assert _is_png(plots.plot_segmentation(result, tmp_path / "g.png", joins=[200]))
