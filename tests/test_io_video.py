"""animacy.io.video: what VideoWriter writes reads back with its frames, size and rate."""
import numpy as np
import pytest

from animacy.io.video import VideoWriter, probe, read_frames


def _frames(count=12, h=48, w=64):
    rng = np.random.default_rng(0)
    base = rng.integers(0, 256, (h // 8, w // 8, 3)).repeat(8, 0).repeat(8, 1).astype(np.uint8)
    return [np.roll(base, 2 * i, axis=1) for i in range(count)]  # blocks moving right


@pytest.mark.parametrize("threads", [None, 1])
def test_written_video_reads_back_frame_for_frame(tmp_path, threads):
    frames = _frames()
    path = tmp_path / "clip.mp4"
    with VideoWriter(path, fps=25, threads=threads) as out:
        for rgb in frames:
            out.write(rgb)
    info = probe(path)
    assert (info.width, info.height, info.frames) == (64, 48, len(frames))
    assert info.fps == pytest.approx(25)
    decoded = [rgb for _, rgb in read_frames(path)]
    assert len(decoded) == len(frames)
    for f, rgb in enumerate(decoded):
        own = np.abs(rgb.astype(float) - frames[f]).mean()
        assert own < 8  # lossy (crf 23, 4:2:0 chroma): about 5 here
        if f:  # and each frame is its own, not its neighbour
            assert own < np.abs(rgb.astype(float) - frames[f - 1]).mean()
