"""animacy: bring any 3D character to life with the motion of a person filmed by one camera.

The pipeline is a chain of functions between small data classes:

    video --capture--> PoseTrack --lift--> Motion (human)
    mesh  --rigging--> Skeleton --skin--> Rig
    Motion + Rig --retarget--> Motion (character) --io--> glTF / BVH
"""
from animacy.errors import AnimacyError, InputError
from animacy.skeleton import Skeleton
from animacy.motion import Motion
from animacy.rig import Rig, deform
from animacy.posetrack import PoseTrack

__version__ = "0.1.0"

__all__ = [
    "AnimacyError",
    "InputError",
    "Skeleton",
    "Motion",
    "Rig",
    "deform",
    "PoseTrack",
    "__version__",
]
