"""The nodes' parameters as data, ROS-free: specs, validation, the robot they name.

The nodes (``coop_kinematics.ros``) declare these specs on an rclpy node
(``coop_kinematics.ros.params.declare_parameters``); the offline analysis
(``analyze_bag``) makes its command-line options from the very same specs. Names, types,
defaults, ranges and descriptions are therefore written once (docs/ros-interface*.md).

What this module offers:

- ``ConfigurationError``: a bad configuration, with a one-line message naming the
  parameter (or file) and what is wrong. Node constructors raise it; ``executors.
  run_node_main`` prints it as one line and exits with code 2; ``analyze_bag`` names the
  option instead.
- ``ParameterSpec(name, default, description, ...)``: one parameter: ``minimum`` /
  ``maximum`` (numbers: a range), ``choices`` (strings, or each element of a string
  array), ``check`` (a function value -> error text or None), ``read_only`` (structural
  parameters: True). The type is the default's (``type_name``). Defaults must not be empty
  lists (rclpy cannot infer their element type).
- ``validate_parameter_value(spec, value)``: error text for a value of the spec's type
  that is invalid (range, choices, ``check``), else None.
- The spec groups the nodes share: ``robot_parameter_specs(prefix)`` (which robot model),
  ``estimator_parameter_specs()`` (how qd/qdd are estimated, which inputs are plausible;
  with the subscription QoS: ``joint_state_input_specs()``), ``runtime_specs()`` (output
  depth, ``executor`` among ``EXECUTOR_CHOICES``, diagnostics period),
  ``cooperation_parameter_specs()`` (the ``cooperation`` node's robots, base poses, frames,
  pairing and outputs); the ``robot_kinematics`` node's own: ``robot_output_specs()``
  (frames, ``outputs`` among ``ROBOT_OUTPUTS``), ``robot_kinematics_method_specs()``,
  ``robot_singularity_specs()``.
- What they mean: ``robot_from_parameters(values, prefix)`` (the model),
  ``estimator_config(values)`` (the ``EstimatorConfig``; ``input_config_changed(current,
  changes)`` it and ``max_abs_joint_value`` after a runtime change), ``base_pose_matrix(xyz_rpy)``,
  ``cooperation_from_parameters(robots, bases)`` (the ``cooperation`` node's pair, ready),
  ``pairing_from_parameters(values)`` (its ``StampPairing`` and ``StalenessJudge``;
  ``set_stale_timeout(pairing, staleness, stale_timeout)`` a runtime change of it),
  ``stale_check_period_s(stale_timeout)`` (how often it checks staleness).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from coop_kinematics.kinematics.method import METHODS
from coop_kinematics.output_messages import RELATIVE_OUTPUT_MESSAGES, ROBOT_OUTPUT_MESSAGES
from coop_kinematics.streams.estimator import ACCELERATION_MODES, EstimatorConfig
from coop_kinematics.streams.pairing import StampPairing
from coop_kinematics.streams.staleness import StalenessJudge

if TYPE_CHECKING:
    from coop_kinematics.cooperation import Cooperation
    from coop_kinematics.robot import Robot

__all__ = [
    "BASE_POSE_KEYS",
    "DEFAULT_EXECUTOR",
    "EXECUTOR_CHOICES",
    "INPUT_QOS_CHOICES",
    "OUTPUTS",
    "ROBOT_OUTPUTS",
    "ConfigurationError",
    "ParameterSpec",
    "base_pose_matrix",
    "cooperation_from_parameters",
    "cooperation_parameter_specs",
    "description_parameter_specs",
    "estimator_config",
    "input_config_changed",
    "joint_state_input_specs",
    "pairing_from_parameters",
    "estimator_parameter_specs",
    "robot_from_parameters",
    "robot_kinematics_method_specs",
    "robot_output_specs",
    "robot_parameter_specs",
    "robot_singularity_specs",
    "runtime_specs",
    "set_stale_timeout",
    "stale_check_period_s",
    "validate_parameter_value",
]


class ConfigurationError(Exception):
    """A configuration problem; ``str(error)`` is one line naming parameter/file and key."""


def _type_name(default: Any) -> str:
    if isinstance(default, bool):
        return "bool"
    if isinstance(default, int):
        return "integer"
    if isinstance(default, float):
        return "double"
    if isinstance(default, str):
        return "string"
    if isinstance(default, (list, tuple)) and default:
        first = default[0]
        for kind, name in ((str, "string"), (float, "double"), (bool, "bool"), (int, "integer")):
            if isinstance(first, kind):
                return f"{name} array"
    raise TypeError(f"unsupported parameter default {default!r}")


@dataclass(frozen=True)
class ParameterSpec:
    """One parameter; see the module docstring."""

    name: str
    default: Any
    description: str
    read_only: bool = True
    minimum: float | None = None
    maximum: float | None = None
    choices: tuple[str, ...] | None = None
    check: Callable[[Any], str | None] | None = None
    constraints: str = ""

    @property
    def type_name(self) -> str:
        """``bool``, ``integer``, ``double``, ``string`` or ``<one of those> array``."""
        return _type_name(self.default)


def validate_parameter_value(spec: ParameterSpec, value: Any) -> str | None:
    """Error text if ``value`` is invalid for ``spec`` (beyond its type), else None."""
    if value is None:  # e.g. `-p name:=[]`: rcl cannot type an empty list
        return f"no value given (expected {spec.type_name})"
    values: Iterable[Any]
    if isinstance(value, (list, tuple)) or hasattr(value, "tolist"):
        values = list(value)
    else:
        values = [value]
    for v in values:
        if (
            isinstance(v, float)
            and not math.isfinite(v)
            and (spec.minimum is not None or spec.maximum is not None)
        ):
            return f"{v} is not a finite number"
        if spec.minimum is not None and isinstance(v, (int, float)) and v < spec.minimum:
            return f"{v} is below the minimum {spec.minimum}"
        if spec.maximum is not None and isinstance(v, (int, float)) and v > spec.maximum:
            return f"{v} is above the maximum {spec.maximum}"
        if spec.choices is not None and v not in spec.choices:
            return f"{v!r} is not one of: {', '.join(spec.choices)}"
    if spec.check is not None:
        return spec.check(value)
    return None


# -- which robot ---------------------------------------------------------------------------


def robot_parameter_specs(prefix: str = "", default_robot: str = "3r") -> tuple[ParameterSpec, ...]:
    """The four parameters that select a robot model, names prefixed with ``prefix``.

    Precedence: a non-empty ``robot_description`` (URDF text, as robot_state_publisher
    takes it) is used and ``robot`` is ignored; otherwise ``robot`` names a built-in robot
    or a ``.yaml``/``.urdf`` file. ``base_link``/``tip_link`` choose the chain of a URDF
    (empty: the URDF's root link and its single leaf).
    """
    who = f"the {prefix.rstrip('_')} robot" if prefix else "the robot"
    return (
        ParameterSpec(
            f"{prefix}robot",
            default_robot,
            f"Model of {who}: a built-in name (3r, 3tr, 2r) or the path of a .yaml or .urdf "
            f"robot file. Ignored when {prefix}robot_description is set.",
        ),
        ParameterSpec(
            f"{prefix}robot_description",
            "",
            f"URDF text of {who} (as robot_state_publisher takes it); when set it is used "
            f"instead of {prefix}robot, with {prefix}base_link/{prefix}tip_link.",
        ),
        ParameterSpec(
            f"{prefix}base_link",
            "",
            f"URDF only: first link of {who}'s chain (empty: the URDF's root link).",
        ),
        ParameterSpec(
            f"{prefix}tip_link",
            "",
            f"URDF only: last link of {who}'s chain (empty: the single leaf below the base).",
        ),
    )


def description_parameter_specs(prefix: str = "", default_robot: str = "",
                                topic: str = "robot_description") -> tuple[ParameterSpec, ...]:
    """:func:`robot_parameter_specs` of a node that can read its robot from a topic: the
    ``<prefix>robot`` text says that with both it and ``<prefix>robot_description`` empty
    the URDF comes from the ``topic`` topic (``coop_kinematics/ros/robot_description.py``)."""
    specs = robot_parameter_specs(prefix, default_robot=default_robot)
    robot_spec = replace(specs[0], description=(
        f"{specs[0].description} Empty, with {prefix}robot_description empty too: the URDF "
        f"published on the {topic} topic (as robot_state_publisher does; reliable, transient "
        "local), read when it arrives and again when it changes."))
    return (robot_spec, *specs[1:])


def robot_from_parameters(values: Mapping[str, Any], prefix: str = "") -> Robot:
    """Load the model that ``values`` (declared with ``robot_parameter_specs(prefix)``) name.

    Raises:
        ConfigurationError: one line: the parameter and the robot file's own message.
    """
    from coop_kinematics import Robot, RobotFileError, load_robot

    description = values[f"{prefix}robot_description"]
    base_link = values[f"{prefix}base_link"] or None
    tip_link = values[f"{prefix}tip_link"] or None
    if description.strip():
        from coop_kinematics.model.urdf import model_from_urdf_string

        source = f"{prefix}robot_description"
        try:
            return Robot(model_from_urdf_string(description, base_link, tip_link, source=source))
        except RobotFileError as exc:
            raise ConfigurationError(f"parameter '{source}': {exc}") from exc
    name = values[f"{prefix}robot"]
    if not name.strip():
        raise ConfigurationError(
            f"parameter '{prefix}robot': empty (give a built-in name, a file path, "
            f"or {prefix}robot_description)"
        )
    is_urdf = name.lower().endswith(".urdf")
    if not is_urdf and (base_link or tip_link):
        raise ConfigurationError(
            f"parameters '{prefix}base_link'/'{prefix}tip_link': only apply to a URDF "
            f"({prefix}robot_description or a .urdf {prefix}robot), not to {name!r}"
        )
    try:
        if is_urdf:
            return load_robot(name, base_link=base_link, tip_link=tip_link)
        return load_robot(name)
    except RobotFileError as exc:
        raise ConfigurationError(f"parameter '{prefix}robot': {exc}") from exc


# -- how each robot's input is taken ---------------------------------------------------------


def estimator_parameter_specs() -> tuple[ParameterSpec, ...]:
    """How qd/qdd are estimated and which joint values are plausible (every node that reads
    joint states: the robot node, the cooperation node, the servo, ``analyze_bag``)."""
    return (
        ParameterSpec(
            "acceleration_mode",
            "estimate",
            "How qdd is obtained: 'estimate' (low-pass filtered finite differences of "
            "velocities over header stamps) or 'zero' (qdd = 0).",
            read_only=False,
            choices=ACCELERATION_MODES,
        ),
        ParameterSpec(
            "acceleration_cutoff_hz",
            20.0,
            "Cutoff (Hz) of the first-order low-pass filter on velocity differences; "
            "0 = unfiltered.",
            read_only=False,
            minimum=0.0,
            maximum=1.0e6,
        ),
        ParameterSpec(
            "estimator_max_gap",
            0.5,
            "A step between a robot's input stamps longer than this (s) resets its qd/qdd "
            "estimator.",
            read_only=False,
            minimum=1.0e-6,
            maximum=3600.0,
        ),
        ParameterSpec(
            "max_abs_joint_value",
            1.0e6,
            "Largest accepted |position| (rad or m) and |velocity| (rad/s or m/s) of a model "
            "joint in joint_states; larger (finite) values are refused as out_of_range.",
            read_only=False,
            minimum=1.0e-6,
            maximum=1.0e308,
        ),
    )


def estimator_config(values: Mapping[str, Any]) -> EstimatorConfig:
    """The estimator settings ``values`` (of ``estimator_parameter_specs``) give.

    Raises:
        ConfigurationError: ``estimator parameters: ...`` (one line).
    """
    try:
        return EstimatorConfig(
            acceleration_mode=values["acceleration_mode"],
            cutoff_hz=values["acceleration_cutoff_hz"],
            max_gap_s=values["estimator_max_gap"],
        )
    except ValueError as exc:
        raise ConfigurationError(f"estimator parameters: {exc}") from exc


def input_config_changed(current: Mapping[str, Any], changes: Mapping[str, Any]
                         ) -> tuple[EstimatorConfig, float]:
    """The estimator settings and the largest plausible joint value after a runtime change:
    ``current["config"]`` with the estimator parameters among ``changes`` applied, and
    ``changes["max_abs_joint_value"]`` or ``current["max_abs_value"]``.

    Raises:
        ValueError: the combination is invalid (``EstimatorConfig``'s message).
    """
    config = current["config"]
    new = EstimatorConfig(
        acceleration_mode=changes.get("acceleration_mode", config.acceleration_mode),
        cutoff_hz=changes.get("acceleration_cutoff_hz", config.cutoff_hz),
        max_gap_s=changes.get("estimator_max_gap", config.max_gap_s),
    )
    return new, changes.get("max_abs_joint_value", current["max_abs_value"])


INPUT_QOS_CHOICES = ("sensor_data", "reliable")
"""The joint_states subscription profiles (``coop_kinematics/ros/qos.py``)."""
EXECUTOR_CHOICES = ("events", "single_threaded")
# single_threaded is the default because only it can count lost input exactly (publisher
# sequence numbers need message info, which rclpy 7.1.6's EventsExecutor cannot deliver):
# under overload a node must say how much it dropped. events costs about 0.6x the CPU per
# message (docs/benchmarks.md "Executors") and is one parameter away.
DEFAULT_EXECUTOR = "single_threaded"


def joint_state_input_specs() -> tuple[ParameterSpec, ...]:
    """Every joint_states node's input parameters: the estimator's
    (``estimator_parameter_specs``) and the subscription QoS (``joint_states_qos``,
    ``joint_states_depth``); the robot node, the cooperation node and the servo share them,
    so they cannot drift apart in names, defaults or ranges."""
    return (
        *estimator_parameter_specs(),
        ParameterSpec(
            "joint_states_qos",
            "sensor_data",
            "joint_states subscription QoS: 'sensor_data' (best effort, matches every "
            "publisher) or 'reliable'.",
            choices=INPUT_QOS_CHOICES,
        ),
        ParameterSpec(
            "joint_states_depth",
            50,
            "joint_states queue depth (keep last) per subscription: 50 rides out a 50 ms "
            "stall at 1 kHz; under overload the oldest input is dropped.",
            minimum=1,
            maximum=10000,
        ),
    )


def runtime_specs() -> tuple[ParameterSpec, ...]:
    """The nodes' ``output_depth``, ``executor`` and ``diagnostics_period``."""
    return (
        ParameterSpec(
            "output_depth",
            10,
            "Queue depth (keep last) of the output publishers.",
            minimum=1,
            maximum=10000,
        ),
        ParameterSpec(
            "executor",
            DEFAULT_EXECUTOR,
            "Executor: 'events' (rclpy EventsExecutor, cheaper; input lost under overload is "
            "estimated from header-stamp gaps) or 'single_threaded' (lost input counted "
            "exactly from publisher sequence numbers: needs message info, which the "
            "EventsExecutor cannot give).",
            choices=EXECUTOR_CHOICES,
        ),
        ParameterSpec(
            "diagnostics_period",
            1.0,
            "Period (s) of the /diagnostics status.",
            minimum=0.01,
            maximum=3600.0,
        ),
    )


# -- the robot_kinematics node ---------------------------------------------------------------

def _check_outputs(value: list[str]) -> str | None:
    if len(set(value)) != len(value):
        return f"{value} lists a topic twice"
    return None


ROBOT_OUTPUTS = tuple(ROBOT_OUTPUT_MESSAGES)
"""The ``robot_kinematics`` node's output topics: pose, twist, twist_local, accel,
accel_local, jacobian (``coop_kinematics/output_messages.py``)."""


def robot_output_specs() -> tuple[ParameterSpec, ...]:
    """The ``robot_kinematics`` node's frames and ``outputs`` (after its robot's four)."""
    return (
        ParameterSpec(
            "base_frame", "", "frame_id of base-frame outputs; empty: the robot file's base frame."
        ),
        ParameterSpec(
            "tip_frame", "", "frame_id of tip-frame (_local) outputs; empty: the robot's tip frame."
        ),
        ParameterSpec(
            "outputs",
            list(ROBOT_OUTPUTS),
            "Topics to create and publish; topics not listed are neither created nor computed.",
            choices=ROBOT_OUTPUTS,
            check=_check_outputs,
        ),
    )


def robot_kinematics_method_specs() -> tuple[ParameterSpec, ...]:
    """Which evaluator the ``robot_kinematics`` node runs (after the input parameters)."""
    return (
        ParameterSpec(
            "kinematics_method",
            "fast",
            "Kinematics evaluator: 'fast' (generated closed forms, filled in place) or "
            "'reference' (the generic matrix-exponential sweep); same numbers to 1e-12.",
            choices=METHODS,
        ),
    )


def robot_singularity_specs() -> tuple[ParameterSpec, ...]:
    """The ``robot_kinematics`` node's singularity warning (its last parameter)."""
    return (
        ParameterSpec(
            "singularity_threshold",
            0.05,
            "Diagnostics WARN when the inverse condition number (sigma_min/sigma_max) of the "
            "Jacobian's linear rows (tip-point velocity) is below this.",
            read_only=False,
            minimum=0.0,
            maximum=1.0,
        ),
    )


# -- the cooperation node ------------------------------------------------------------------

OUTPUTS = tuple(RELATIVE_OUTPUT_MESSAGES)
"""The ``cooperation`` node's output topics, in the order it publishes them: relative_pose,
relative_twist, relative_velocity, relative_twist_part, relative_accel, relative_jacobian
(``coop_kinematics/output_messages.py``)."""

BASE_POSE_KEYS = ("tool_base_pose", "part_base_pose")
"""The ``cooperation`` node's base pose parameters (``cooperation_from_parameters``)."""


def _check_pose6(value: list[float]) -> str | None:
    if len(value) != 6:
        return f"expected 6 numbers [x, y, z, roll, pitch, yaw], got {len(value)}"
    if not all(math.isfinite(v) for v in value):
        return f"{value} holds a non-finite number"
    return None


def base_pose_matrix(xyz_rpy: list[float]) -> np.ndarray:
    """4x4 pose from ``[x, y, z, roll, pitch, yaw]`` (URDF rpy: Rz(yaw) Ry(pitch) Rx(roll))."""
    from coop_kinematics.rotation import rotation_from_rpy

    pose = np.eye(4)
    pose[:3, :3] = rotation_from_rpy(*xyz_rpy[3:])
    pose[:3, 3] = xyz_rpy[:3]
    return pose


def cooperation_from_parameters(robots: Mapping[str, Robot], bases: Mapping[str, list[float]]
                                ) -> Cooperation:
    """The ``Cooperation`` of ``robots["tool"]`` and ``robots["part"]`` with the base poses
    ``bases["tool_base_pose"]`` / ``bases["part_base_pose"]`` ([x, y, z, roll, pitch, yaw]),
    evaluated once so that its first real evaluation is not delayed."""
    from coop_kinematics.cooperation import Cooperation

    cooperation = Cooperation(
        robots["tool"],
        robots["part"],
        base_pose_matrix(bases["tool_base_pose"]),
        base_pose_matrix(bases["part_base_pose"]),
    )
    # the constructor built (and with numba compiled, or loaded from numba's cache) the
    # generated code; one evaluation now, so the first message is not delayed
    cooperation.evaluate(
        np.zeros(cooperation.n_tool), None, None, np.zeros(cooperation.n_part), None, None
    )
    return cooperation


def stale_check_period_s(stale_timeout: float) -> float:
    """How often (s) the ``cooperation`` node checks staleness: ``min(0.05, stale_timeout /
    4)``."""
    return min(0.05, stale_timeout / 4.0)


def pairing_from_parameters(values: Mapping[str, Any]) -> tuple[StampPairing, StalenessJudge]:
    """The ``cooperation`` node's pairing (``max_skew``, ``pair_buffer``; states stamped more
    than ``stale_timeout`` behind the other robot's latest never pair) and staleness judge
    (``stale_timeout``; a late check counts at most two check periods)."""
    stale_timeout = float(values["stale_timeout"])
    pairing = StampPairing(round(values["max_skew"] * 1e9), int(values["pair_buffer"]),
                           late_limit_ns=round(stale_timeout * 1e9))
    staleness = StalenessJudge(stale_timeout, stall_s=2.0 * stale_check_period_s(stale_timeout))
    return pairing, staleness


def set_stale_timeout(pairing: StampPairing, staleness: StalenessJudge,
                      stale_timeout: float) -> float:
    """A runtime change of ``stale_timeout``, applied to the ``pairing`` and ``staleness`` that
    ``pairing_from_parameters`` built, by the same rules; returns the new check period (s)."""
    pairing.late_limit_ns = round(stale_timeout * 1e9)
    staleness.timeout_s = stale_timeout
    staleness.stall_s = 2.0 * stale_check_period_s(stale_timeout)
    return stale_check_period_s(stale_timeout)


def cooperation_parameter_specs() -> tuple[ParameterSpec, ...]:
    """The ``cooperation`` node's own parameters, in its order: the two robots, their base
    poses, the frames, the pairing (``max_skew``, ``stale_timeout``, ``pair_buffer``) and
    ``outputs`` (the estimator's, the QoS and the runtime ones follow them in the node)."""
    return (
        # tool_robot / part_robot (built-in name or file), *_robot_description (URDF text),
        # *_base_link / *_tip_link: the tool robot carries {T}, the part robot {S}
        *description_parameter_specs("tool_", "3tr", "tool/robot_description"),
        *description_parameter_specs("part_", "2r", "part/robot_description"),
        ParameterSpec(
            "tool_base_pose",
            [0.0] * 6,
            "Pose of the tool robot's base in world_frame: [x, y, z, roll, pitch, yaw] "
            "(m, rad; URDF fixed-axis rpy).",
            read_only=False,
            check=_check_pose6,
        ),
        ParameterSpec(
            "part_base_pose",
            [0.0] * 6,
            "Pose of the part robot's base in world_frame: [x, y, z, roll, pitch, yaw] (m, rad).",
            read_only=False,
            check=_check_pose6,
        ),
        ParameterSpec(
            "world_frame",
            "world",
            "Name of the common frame the two base poses are given in (reported in "
            "diagnostics; outputs are in the part/tool frames).",
        ),
        ParameterSpec(
            "part_frame", "", "frame_id of part-frame outputs; empty: the part robot's tip frame."
        ),
        ParameterSpec(
            "tool_frame",
            "",
            "frame_id of tool-frame outputs (relative_twist_part, body_frame_id of "
            "relative_velocity); empty: the tool robot's tip frame.",
        ),
        ParameterSpec(
            "max_skew",
            0.005,
            "Largest difference (s) between the header stamps of the two states of a pair.",
            read_only=False,
            minimum=0.0,
            maximum=10.0,
        ),
        ParameterSpec(
            "stale_timeout",
            0.25,
            "A robot with no accepted joint_states for longer than this (s) is stale: "
            "diagnostics ERROR naming it, no output.",
            read_only=False,
            minimum=0.001,
            maximum=3600.0,
        ),
        ParameterSpec(
            "pair_buffer",
            64,
            "States of one robot kept waiting for a partner (oldest dropped beyond).",
            minimum=1,
            maximum=100000,
        ),
        ParameterSpec(
            "outputs",
            list(OUTPUTS),
            "Topics to create and publish; topics not listed are neither created nor filled.",
            choices=OUTPUTS,
            check=_check_outputs,
        ),
    )
