"""ROS-free input side of the nodes and of the offline analysis: one robot's stream, two
robots paired.

The same code runs in ``robot_kinematics``, in ``cooperation`` and offline on recordings,
so the offline numbers are the live ones:

- :mod:`.validation`: ``RejectReason``, ``Rejection``, ``JointStateValidator`` (JointState-like
  input against a model's joint names);
- :mod:`.estimator`: ``EstimatorConfig``, ``DerivativeEstimator`` (qd/qdd from stamped
  samples; per sample and per chunk, the same compiled step);
- :mod:`.robot_stream`: ``RobotStream`` (validate -> estimate -> evaluate the robot's
  kinematics row -> finite check; per input and per block);
- :mod:`.pairing`: ``StampPairing`` (two robots' states by stamp, decided at arrival);
- :mod:`.staleness`: ``StalenessJudge`` (waiting for first / live / stale per robot, from
  arrivals, immune to the judging process's own stalls);
- :mod:`.counting`: ``InputCounter``, ``SequenceGapCounter``, ``StampGapCounter``,
  ``InputStamps`` (accepted / refused / lost inputs; the zero-stamp rule);
- :mod:`.kernels`: the compiled per-sample arithmetic (numba when enabled, else the same
  Python); :mod:`.arrival_kernels` the compiled per-arrival rules of pairing, staleness and
  stamp gaps (one call per event, or a block of recorded arrivals: the same functions);
- :mod:`.joint_state_cdr`: ``JointStateReader``, ``read_known_joint_state``,
  ``gather_known``: serialized JointState bytes read without message objects, the one
  hand-written reader (the nodes' subscriptions, analyze_bag's recordings).
- :mod:`.joint_state_intake`: ``JointStateIntake``, ``read_and_take``: "read a JointState,
  reject it if malformed, take it into the stream", once for the nodes and analyze_bag.

Nothing here imports rclpy or a ROS message package.
"""

from coop_kinematics.streams.counting import (
    InputCounter,
    InputStamps,
    PeriodCounts,
    SequenceGapCounter,
    StampGapCounter,
)
from coop_kinematics.streams.estimator import (
    DerivativeEstimator,
    EstimateChunk,
    EstimatorConfig,
    ResetCause,
)
from coop_kinematics.streams.pairing import PART, ROLES, TOOL, StampPairing, pair_stamp
from coop_kinematics.streams.robot_stream import RobotStream, StreamBlock
from coop_kinematics.streams.staleness import Liveness, StalenessJudge
from coop_kinematics.streams.validation import (
    BlockCheck,
    JointStateValidator,
    Rejection,
    RejectReason,
)

__all__ = [
    "PART",
    "ROLES",
    "TOOL",
    "BlockCheck",
    "DerivativeEstimator",
    "EstimateChunk",
    "EstimatorConfig",
    "InputCounter",
    "InputStamps",
    "JointStateValidator",
    "Liveness",
    "PeriodCounts",
    "RejectReason",
    "Rejection",
    "ResetCause",
    "RobotStream",
    "SequenceGapCounter",
    "StalenessJudge",
    "StampGapCounter",
    "StampPairing",
    "StreamBlock",
    "pair_stamp",
]
