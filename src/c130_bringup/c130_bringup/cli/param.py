"""``ros2 param list | get | set | describe``, as ros2param has them, through the nodes'
parameter services. What our nodes declare comes from their parameter tables
(``c130_fuel_sim.parameters``, ``c130_ftc_controllers.registry``), so ``describe`` shows
each one's meaning, range and allowed values, and a refused ``set`` the node's sentence.

Where ros2param prints a refusal or a missing parameter and still exits 0, this one exits
1, so a script can tell.
"""
from __future__ import annotations

import re
import sys

import rclpy
from rcl_interfaces.msg import Parameter as ParameterMsg, ParameterType
from rclpy.parameter import get_parameter_value
from rclpy.parameter_client import AsyncParameterClient

from c130_bringup.cli import Verb
from c130_bringup.cli.discovery import (
    absolute_node_name,
    add_discovery_arguments,
    cli_node,
    discover,
    find_node,
    node_names,
)

#: How long a service call may take once the node's services are there.
CALL_TIMEOUT = 10.0
SERVICE_TIMEOUT = 5.0
DEFAULT_NODE_TIMEOUT = 3.0

TYPE_NAMES = {
    ParameterType.PARAMETER_BOOL: "boolean",
    ParameterType.PARAMETER_INTEGER: "integer",
    ParameterType.PARAMETER_DOUBLE: "double",
    ParameterType.PARAMETER_STRING: "string",
    ParameterType.PARAMETER_BYTE_ARRAY: "byte array",
    ParameterType.PARAMETER_BOOL_ARRAY: "boolean array",
    ParameterType.PARAMETER_INTEGER_ARRAY: "integer array",
    ParameterType.PARAMETER_DOUBLE_ARRAY: "double array",
    ParameterType.PARAMETER_STRING_ARRAY: "string array",
    ParameterType.PARAMETER_NOT_SET: "not set",
}
#: ros2param's label and the ParameterValue field of each type.
_VALUES = {
    ParameterType.PARAMETER_BOOL: ("Boolean value is:", "bool_value"),
    ParameterType.PARAMETER_INTEGER: ("Integer value is:", "integer_value"),
    ParameterType.PARAMETER_DOUBLE: ("Double value is:", "double_value"),
    ParameterType.PARAMETER_STRING: ("String value is:", "string_value"),
    ParameterType.PARAMETER_BYTE_ARRAY: ("Byte values are:", "byte_array_value"),
    ParameterType.PARAMETER_BOOL_ARRAY: ("Boolean values are:", "bool_array_value"),
    ParameterType.PARAMETER_INTEGER_ARRAY: ("Integer values are:", "integer_array_value"),
    ParameterType.PARAMETER_DOUBLE_ARRAY: ("Double values are:", "double_array_value"),
    ParameterType.PARAMETER_STRING_ARRAY: ("String values are:", "string_array_value"),
}


def value_text(value, hide_type: bool = False) -> str:
    """A ParameterValue as ``ros2 param get`` prints it: 'Double value is: 0.05'.
    ValueError for a value that is not set."""
    if value.type not in _VALUES:
        raise ValueError("Parameter not set." if value.type == ParameterType.PARAMETER_NOT_SET
                         else f"Unknown parameter type '{value.type}'")
    label, field = _VALUES[value.type]
    python = getattr(value, field)
    python = python.tolist() if hasattr(python, "tolist") else python
    return str(python) if hide_type else f"{label} {python}"


def describe_text(descriptor) -> str:
    """A ParameterDescriptor as ``ros2 param describe`` prints it."""
    lines = [f"Parameter name: {descriptor.name}",
             f"  Type: {TYPE_NAMES.get(descriptor.type, descriptor.type)}"]
    if descriptor.description:
        lines.append(f"  Description: {descriptor.description}")
    lines.append("  Constraints:")
    if descriptor.read_only:
        lines.append("    Read only: true")
    ranges = list(descriptor.floating_point_range) + list(descriptor.integer_range)
    if ranges:
        lines += [f"    Min value: {ranges[0].from_value}", f"    Max value: {ranges[0].to_value}"]
        if ranges[0].step:
            lines.append(f"    Step: {ranges[0].step}")
    if descriptor.additional_constraints:
        lines.append(f"    Additional constraints: {descriptor.additional_constraints}")
    return "\n".join(lines)


# --- the calls ------------------------------------------------------------------------------
def _client(node, remote: str):
    client = AsyncParameterClient(node, remote)
    if not client.wait_for_services(timeout_sec=SERVICE_TIMEOUT):
        raise RuntimeError("Wait for service timed out waiting for parameter services for "
                           f"node {remote}")
    return client


def _result(node, remote: str, future):
    rclpy.spin_until_future_complete(node, future, timeout_sec=CALL_TIMEOUT)
    if not future.done() or future.result() is None:
        raise RuntimeError(f"Exception while calling service of node '{remote}': "
                           f"{future.exception() if future.done() else 'no answer'}")
    return future.result()


def _remote_node(node, args) -> str | None:
    """The absolute name of the node ``args`` names, once the graph shows it."""
    name = absolute_node_name(args.node_name)
    return name if find_node(node, name, args.timeout, args.include_hidden_nodes) else None


def add_node_arguments(parser, optional: bool = False) -> None:
    add_discovery_arguments(parser)
    parser.add_argument("node_name", nargs="?" if optional else None,
                        help="Name of the ROS node")
    parser.add_argument("--include-hidden-nodes", action="store_true",
                        help="Consider hidden nodes as well")
    parser.add_argument("--timeout", metavar="N", type=float, default=DEFAULT_NODE_TIMEOUT,
                        help="Wait for N seconds until node becomes available (default "
                        "%(default)s sec: there is no daemon here that knows the graph)")


# --- list -----------------------------------------------------------------------------------
def add_list_arguments(parser) -> None:
    add_node_arguments(parser, optional=True)
    parser.add_argument("--filter", help="Only parameters matching the regex expression will "
                        "be showed. Supports `re` regex syntax.")
    parser.add_argument("--param-prefixes", nargs="+", default=[],
                        help="Only list parameters with the provided prefixes")
    parser.add_argument("--param-type", action="store_true",
                        help="Print parameter types with parameter names")


def list_parameters(args):
    pattern = re.compile(args.filter) if args.filter else None
    with cli_node(args) as node:
        if args.node_name:
            remote = _remote_node(node, args)
            if remote is None:
                return "Node not found"
            remotes = [remote]
        else:
            discover(node, args)
            remotes = node_names(node, args.include_hidden_nodes)
        for remote in remotes:
            try:
                client = _client(node, remote)
            except RuntimeError as err:
                print(err)
                continue
            names = sorted(_result(node, remote, client.list_parameters(
                args.param_prefixes or None)).result.names)
            names = [n for n in names if pattern is None or pattern.match(n)]
            if not args.node_name and names:
                print(f"{remote}:")
            types = {}
            if args.param_type and names:
                types = {d.name: TYPE_NAMES[d.type] for d in _result(
                    node, remote, client.describe_parameters(names)).descriptors}
            for name in names:
                print(f"  {name}" + (f" (type: {types[name]})" if args.param_type else ""))


# --- get / set / describe ---------------------------------------------------------------------
def add_get_arguments(parser) -> None:
    add_node_arguments(parser)
    parser.add_argument("parameter_name", help="Name of the parameter")
    parser.add_argument("--hide-type", action="store_true", help="Hide the type information")


def _call(args, request):
    """The response to ``request(client)`` from the parameter services of the node that
    ``args`` names; RuntimeError('Node not found') if the graph does not show it."""
    with cli_node(args) as node:
        remote = _remote_node(node, args)
        if remote is None:
            raise RuntimeError("Node not found")
        return _result(node, remote, request(_client(node, remote)))


def get(args):
    values = _call(args, lambda client: client.get_parameters([args.parameter_name])).values
    if not values:
        return "Parameter not set"
    try:
        print(value_text(values[0], args.hide_type))
    except ValueError as err:
        return str(err)


def add_set_arguments(parser) -> None:
    add_node_arguments(parser)
    parser.add_argument("parameter_name", help="Name of the parameter")
    parser.add_argument("value", help="Value of the parameter (YAML: 0.05, true, [1, 2], "
                        "text)")


def set_(args):
    parameter = ParameterMsg(name=args.parameter_name,
                             value=get_parameter_value(string_value=args.value))
    (result,) = _call(args, lambda client: client.set_parameters([parameter])).results
    if result.successful:
        print("Set parameter successful" + (f": {result.reason}" if result.reason else ""))
        return None
    print("Setting parameter failed" + (f": {result.reason}" if result.reason else ""),
          file=sys.stderr)
    return 1


def add_describe_arguments(parser) -> None:
    add_node_arguments(parser)
    parser.add_argument("parameter_names", nargs="+", help="Names of the parameters")


def describe(args):
    response = _call(args, lambda client: client.describe_parameters(args.parameter_names))
    for descriptor in response.descriptors:
        print(describe_text(descriptor))


VERBS = {
    "describe": Verb("Show descriptive information about declared parameters",
                     add_describe_arguments, describe),
    "get": Verb("Get a parameter of a node", add_get_arguments, get),
    "list": Verb("Output a list of available parameters", add_list_arguments, list_parameters),
    "set": Verb("Set a parameter of a node", add_set_arguments, set_),
}
