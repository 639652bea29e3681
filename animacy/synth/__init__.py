"""Synthetic ground truth: render motion capture (or generated motions) to test videos.

* :func:`animacy.synth.clip.render_clip` — motion → video frames + truth PoseTrack
  (optionally ``DIR/video.mp4`` and ``DIR/truth.json``);
* :func:`animacy.synth.motions.generate_motion` — walk, turn, wave, jump, crouch;
* :mod:`animacy.synth.performer` — the mannequin; :mod:`animacy.synth.scene` — cameras,
  backgrounds and lighting from a seed.
"""
from animacy.synth.clip import SynthClip, render_clip
from animacy.synth.motions import KINDS, generate_motion
from animacy.synth.scene import CameraSpec

__all__ = ["CameraSpec", "KINDS", "SynthClip", "generate_motion", "render_clip"]
