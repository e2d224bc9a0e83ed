"""Parameters declared from one table (``parameters``): rclpy already refuses a wrong
type or an out-of-range number when a parameter is declared or set; this module adds
choices for strings and element ranges for arrays, applies the same checks to run-time
``set_parameters`` calls, refuses overrides nobody declares (a misspelt key), and words
every refusal as a sentence that names the parameter and what it may be.
"""
from __future__ import annotations

from typing import Any

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.exceptions import (
    InvalidParameterTypeException,
    InvalidParameterValueException,
    ParameterException,
)
from rclpy.node import Node
from rclpy.parameter import Parameter

from .parameters import Param, ParameterError
from .rclpy_internals import declared_parameters, parameter_overrides


def descriptor(param: Param) -> ParameterDescriptor:
    """The descriptor ``ros2 param describe`` shows: meaning, constraints and ranges."""
    described = ParameterDescriptor(description=param.description,
                                    additional_constraints=param.allowed())
    if param.bounds and not isinstance(param.default, (list, tuple)):
        low, high = param.bounds
        if param.integral:
            described.integer_range = [IntegerRange(from_value=int(low), to_value=int(high),
                                                    step=1)]
        else:
            described.floating_point_range = [FloatingPointRange(
                from_value=float(low), to_value=float(high), step=0.0)]
    return described


_ROS_OWNED_PARAMETERS = {"use_sim_time", "start_type_description_service"}
#: The standard ``qos_overrides./topic.publisher|subscription.<policy>`` parameters, which
#: rclpy declares itself for every entity created with overriding options.
QOS_OVERRIDE_PREFIX = "qos_overrides."


def check_qos_overrides(node: Node) -> None:
    """ParameterError for a QoS override that names no publisher or subscription of the
    node (rclpy would ignore it without a word)."""
    unused = sorted(name for name in parameter_overrides(node)
                    if name.startswith(QOS_OVERRIDE_PREFIX) and not node.has_parameter(name))
    if unused:
        known = sorted(name for name in declared_parameters(node) if name.startswith(QOS_OVERRIDE_PREFIX))
        raise ParameterError(f"unknown parameter '{unused[0]}'; this node's QoS overrides are "
                             + ", ".join(known))


def declare_params(node: Node, table: tuple[Param, ...]) -> dict[str, Any]:
    """Declare the table on ``node``, validate every value, and keep validating run-time
    changes. Returns the start-up values by name; raises ParameterError."""
    by_name = {p.name: p for p in table}
    # rclpy silently ignores overrides nobody declares; a misspelt key in a params file
    # would leave the node running on a default, so refuse it.
    unknown = sorted(name for name in set(parameter_overrides(node)) - set(by_name)
                     - _ROS_OWNED_PARAMETERS if not name.startswith(QOS_OVERRIDE_PREFIX))
    if unknown:
        raise ParameterError(f"unknown parameter '{unknown[0]}'; this node takes "
                             + ", ".join(sorted(by_name)))
    for param in table:
        _widen_override(node, param)
        try:
            node.declare_parameter(param.name, param.default, descriptor(param))
        except InvalidParameterTypeException as err:
            raise ParameterError(f"parameter '{param.name}' has the wrong type ({err}); "
                                 f"it must be {param.allowed()}") from None
        except (InvalidParameterValueException, ParameterException):
            value = parameter_overrides(node)[param.name].value
            raise ParameterError(f"parameter '{param.name}' is {value!r}; "
                                 f"it must be {param.allowed()}") from None
    values = {p.name: node.get_parameter(p.name).value for p in table}
    for param in table:
        param.check(values[param.name])

    def on_set(parameters) -> SetParametersResult:
        for parameter in parameters:
            if parameter.name in by_name:
                try:
                    by_name[parameter.name].check(parameter.value)
                except ParameterError as err:
                    return SetParametersResult(successful=False, reason=str(err))
        return SetParametersResult(successful=True)

    node.add_on_set_parameters_callback(on_set)
    return values


def _widen_override(node: Node, param: Param) -> None:
    """Let ``-p noise_sigma:=0`` mean 0.0 and ``-p fault:=2`` the fault '2': YAML and the
    command line write a whole number without a point or quotes, and rclpy would refuse an
    INTEGER for a DOUBLE or a STRING parameter (``Param.coerce``)."""
    override = parameter_overrides(node).get(param.name)
    if override is None or override.type_ not in (Parameter.Type.INTEGER,
                                                   Parameter.Type.INTEGER_ARRAY):
        return
    value = param.coerce(list(override.value) if override.type_ == Parameter.Type.INTEGER_ARRAY
                         else override.value)
    if value != override.value or type(value) is not type(override.value):
        parameter_overrides(node)[param.name] = Parameter(param.name, value=value)
