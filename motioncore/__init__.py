"""motioncore: motion signals as variable harmonic components (pure NumPy/SciPy).

Implements Gomes, Velho, da Silva & Goldenstein, *Motion Processing Using
Variable Harmonic Components*: BVH/JSON motion I/O, cycle detection by windowed
circular autocorrelation, the Lapped Cosine Transform, retiming
(cyclification), the harmonic decomposition and motion filters.

Nothing here does HTTP; the only file I/O is ``read_bvh``/``write_bvh``.
"""

from .errors import BVHParseError, MotionError, MotionValidationError, ParameterError
from .motion import Joint, Motion, Skeleton
from .bvh import BVHWarning, format_bvh, parse_bvh, read_bvh, write_bvh
from .motion_json import motion_from_json, motion_to_json
from .cycles import (
    ChannelCycle,
    CycleAnalysis,
    GroupCycle,
    TrackPoint,
    default_joint_groups,
    detect_cycles,
)
from .lct import LappedCosineTransform, LCTImage, ilct, lct

__all__ = [
    "BVHParseError",
    "MotionError",
    "MotionValidationError",
    "ParameterError",
    "Joint",
    "Motion",
    "Skeleton",
    "BVHWarning",
    "format_bvh",
    "parse_bvh",
    "read_bvh",
    "write_bvh",
    "motion_from_json",
    "motion_to_json",
    "ChannelCycle",
    "CycleAnalysis",
    "GroupCycle",
    "TrackPoint",
    "default_joint_groups",
    "detect_cycles",
    "LappedCosineTransform",
    "LCTImage",
    "ilct",
    "lct",
]
