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
from .rotations import ExpmapBasis, euler_to_quaternions, from_expmap, quaternions_to_euler, to_expmap, unwrap_rotations, wrap_rotations
from .root_motion import RootSplit, join_root_translation, split_root_translation
from .cycles import (
    ChannelCycle,
    CycleAnalysis,
    GroupCycle,
    SeamCycle,
    TrackPoint,
    default_joint_groups,
    detect_cycles,
)
from .lct import LappedCosineTransform, LCTImage, ilct, lct
from .quality import (
    acceleration_ratio,
    envelope_error,
    jump_ratio,
    loop_seam,
    npss,
    overshoot,
    period_error,
    phase_coupling_change,
    phase_lag_cycles,
    spectral_distance,
    yin_period,
)
from .retime import RetimePlan, RetimeQuality, RetimeReport, RetimeResult, prepare_retime, retime
from .harmonics import HarmonicDecomposition, PhaseRelation, decompose_harmonics, retime_harmonic, synthesize
from .filters import edit_harmonics, equalize, texture_gain
from .frame_rate import resample_frame_rate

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
    "ExpmapBasis",
    "euler_to_quaternions",
    "from_expmap",
    "quaternions_to_euler",
    "to_expmap",
    "unwrap_rotations",
    "wrap_rotations",
    "RootSplit",
    "join_root_translation",
    "split_root_translation",
    "ChannelCycle",
    "CycleAnalysis",
    "GroupCycle",
    "SeamCycle",
    "TrackPoint",
    "default_joint_groups",
    "detect_cycles",
    "LappedCosineTransform",
    "LCTImage",
    "ilct",
    "lct",
    "acceleration_ratio",
    "envelope_error",
    "jump_ratio",
    "loop_seam",
    "npss",
    "overshoot",
    "period_error",
    "phase_coupling_change",
    "phase_lag_cycles",
    "spectral_distance",
    "yin_period",
    "RetimeQuality",
    "RetimeReport",
    "RetimeResult",
    "retime",
    "prepare_retime",
    "RetimePlan",
    "HarmonicDecomposition",
    "PhaseRelation",
    "decompose_harmonics",
    "retime_harmonic",
    "synthesize",
    "edit_harmonics",
    "equalize",
    "texture_gain",
    "resample_frame_rate",
]
