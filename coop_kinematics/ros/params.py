"""Parameters on an rclpy node: declaration with descriptors and ranges, runtime validation.

The specs themselves, ``ParameterSpec``, ``ConfigurationError`` and
``validate_parameter_value`` are ROS-free and live in :mod:`coop_kinematics.parameters`
(re-exported here); this module is the rclpy side:

- ``declare_parameters(node, specs) -> dict``: declares all of them and returns their
  validated values; raises ``ConfigurationError`` on a wrong type, an out-of-range or
  otherwise invalid value.
- ``install_runtime_validation(node, specs, apply)``: refuses invalid runtime changes
  with a reason (``SetParametersResult.reason``); valid ones are passed as a dict to
  ``apply(changes)``, which may refuse with an error string too.
- ``parameter_type(spec)`` / ``descriptor(spec)``: the rcl_interfaces ParameterType and
  ParameterDescriptor (description, ranges ``ros2 param describe`` shows and rclpy
  enforces, constraints text, read_only).

Integer arrays are accepted for double-array parameters: ``-p tool_base_pose:=[0,0,0,0,0,0]``
means six 0.0 (double-array parameters are declared with dynamic typing and their type is
checked here instead: an integer array is converted to floats, any other type refused as
before). Scalars keep rclpy's strict typing (``-p max_skew:=1`` is refused: write 1.0).

Defaults must not be empty lists (rclpy cannot infer their element type).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    ParameterType,
    SetParametersResult,
)
from rclpy.exceptions import (
    InvalidParameterTypeException,
    InvalidParameterValueException,
    ParameterException,
)
from rclpy.parameter import Parameter

from coop_kinematics.parameters import (
    ConfigurationError,
    ParameterSpec,
    validate_parameter_value,
)

__all__ = [
    "ConfigurationError",
    "ParameterSpec",
    "declare_parameters",
    "descriptor",
    "install_runtime_validation",
    "parameter_type",
    "validate_parameter_value",
]


# each ParameterType by the name ``ParameterSpec.type_name`` gives its default's type
_TYPES = {
    "bool": ParameterType.PARAMETER_BOOL,
    "integer": ParameterType.PARAMETER_INTEGER,
    "double": ParameterType.PARAMETER_DOUBLE,
    "string": ParameterType.PARAMETER_STRING,
    "string array": ParameterType.PARAMETER_STRING_ARRAY,
    "double array": ParameterType.PARAMETER_DOUBLE_ARRAY,
    "integer array": ParameterType.PARAMETER_INTEGER_ARRAY,
    "bool array": ParameterType.PARAMETER_BOOL_ARRAY,
}
_TYPE_NAMES = {ptype: name for name, ptype in _TYPES.items()}


def parameter_type(spec: ParameterSpec) -> int:
    """The rcl_interfaces ParameterType of ``spec`` (from its default)."""
    return _TYPES[spec.type_name]


def _integers_for_doubles(spec: ParameterSpec, param: Parameter) -> bool:
    return (parameter_type(spec) == ParameterType.PARAMETER_DOUBLE_ARRAY
            and param.type_.value == ParameterType.PARAMETER_INTEGER_ARRAY)


def _type_accepted(spec: ParameterSpec, param: Parameter) -> bool:
    """``param`` is of the spec's type, or an integer array for a double array."""
    return param.type_.value == parameter_type(spec) or _integers_for_doubles(spec, param)


def _spec_value(spec: ParameterSpec, param: Parameter) -> Any:
    """``param``'s value as the spec takes it: arrays as lists, integers given for a double
    array as floats."""
    value = param.value
    if isinstance(value, tuple) or hasattr(value, "tolist"):
        value = list(value)
    return [float(v) for v in value] if _integers_for_doubles(spec, param) else value


def descriptor(spec: ParameterSpec) -> ParameterDescriptor:
    """The ParameterDescriptor of ``spec`` (description, ranges, constraints text, read_only)."""
    ptype = parameter_type(spec)
    constraints = [spec.constraints] if spec.constraints else []
    if spec.choices:
        constraints.append("one of: " + ", ".join(spec.choices))
    result = ParameterDescriptor(
        name=spec.name,
        type=ptype,
        description=spec.description,
        additional_constraints="; ".join(constraints),
        read_only=spec.read_only,
        # double arrays also take integer arrays (converted): the type is checked here
        dynamic_typing=ptype == ParameterType.PARAMETER_DOUBLE_ARRAY,
    )
    low, high = spec.minimum, spec.maximum
    if low is None and high is None:
        return result
    if ptype in (ParameterType.PARAMETER_DOUBLE, ParameterType.PARAMETER_DOUBLE_ARRAY):
        result.floating_point_range = [FloatingPointRange(
            from_value=float(-math.inf if low is None else low),
            to_value=float(math.inf if high is None else high), step=0.0)]
    elif ptype in (ParameterType.PARAMETER_INTEGER, ParameterType.PARAMETER_INTEGER_ARRAY):
        result.integer_range = [IntegerRange(
            from_value=int(-(2**63) if low is None else low),
            to_value=int(2**63 - 1 if high is None else high), step=1)]
    return result


def _describe_value(param: Parameter) -> str:
    return f"{param.value!r} ({_TYPE_NAMES.get(param.type_.value, param.type_.name)})"


def _given_parameter(node, spec: ParameterSpec) -> Parameter:
    """The value given for ``spec`` that its descriptor refused: rclpy leaves a refused
    parameter undeclared and its exceptions carry only text, so the parameter is declared
    again with any type and no range (the node stops right after, with the one line)."""
    return node.declare_parameter(spec.name, None, ParameterDescriptor(dynamic_typing=True))


def declare_parameters(node, specs: Sequence[ParameterSpec]) -> dict[str, Any]:
    """Declare ``specs`` on ``node``; return ``{name: value}``; raise ConfigurationError."""
    values: dict[str, Any] = {}
    for spec in specs:
        try:
            param = node.declare_parameter(spec.name, spec.default, descriptor(spec))
        except InvalidParameterTypeException as exc:
            given = _given_parameter(node, spec)
            shown = _describe_value(given) if given.value is not None else ""
            raise ConfigurationError(
                f"parameter '{spec.name}': expected {spec.type_name}, got {shown}".rstrip()
            ) from exc
        except InvalidParameterValueException as exc:
            given = _given_parameter(node, spec).value
            value = given if given is not None else spec.default
            problem = validate_parameter_value(spec, value) or "value refused"
            raise ConfigurationError(f"parameter '{spec.name}': {problem}") from exc
        except ParameterException as exc:
            raise ConfigurationError(f"parameter '{spec.name}': {exc}") from exc
        if param.value is not None and not _type_accepted(spec, param):
            raise ConfigurationError(
                f"parameter '{spec.name}': expected {spec.type_name}, "
                f"got {_describe_value(param)}"
            )
        value = _spec_value(spec, param)
        problem = validate_parameter_value(spec, value)  # param.value None: no value given
        if problem is not None:
            raise ConfigurationError(f"parameter '{spec.name}': {problem}")
        values[spec.name] = value
    return values


def install_runtime_validation(
    node,
    specs: Sequence[ParameterSpec],
    apply: Callable[[dict[str, Any]], str | None] | None = None,
) -> None:
    """Refuse invalid runtime parameter changes; pass valid changes to ``apply``."""
    by_name = {spec.name: spec for spec in specs}

    def on_set(parameters: list[Parameter]) -> SetParametersResult:
        changes: dict[str, Any] = {}
        for param in parameters:
            spec = by_name.get(param.name)
            if spec is None:
                continue
            if not _type_accepted(spec, param):
                return SetParametersResult(
                    successful=False,
                    reason=f"parameter '{param.name}': expected {spec.type_name}",
                )
            value = _spec_value(spec, param)
            problem = validate_parameter_value(spec, value)
            if problem is not None:
                return SetParametersResult(
                    successful=False, reason=f"parameter '{param.name}': {problem}"
                )
            changes[param.name] = value
        if changes and apply is not None:
            problem = apply(changes)
            if problem is not None:
                return SetParametersResult(successful=False, reason=problem)
        return SetParametersResult(successful=True)

    node.add_on_set_parameters_callback(on_set)
