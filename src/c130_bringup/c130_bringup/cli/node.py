"""``ros2 node list | info``, as ros2node has them."""
from __future__ import annotations

import sys

from rclpy.action.graph import (
    get_action_client_names_and_types_by_node,
    get_action_server_names_and_types_by_node,
)
from rclpy.node import HIDDEN_NODE_PREFIX

from c130_bringup.cli import Verb
from c130_bringup.cli.discovery import (
    LOOKUP_TIMEOUT,
    absolute_node_name,
    add_discovery_arguments,
    cli_node,
    discover,
    find_node,
    node_names,
    split_node_name,
)

NONUNIQUE_WARNING = ("There are {count} nodes in the graph with the exact name \"{name}\". "
                     "You are seeing information about only one of them.")


def add_list_arguments(parser) -> None:
    add_discovery_arguments(parser)
    parser.add_argument("-a", "--all", action="store_true",
                        help="Display all nodes even hidden ones")
    parser.add_argument("-c", "--count-nodes", action="store_true",
                        help="Only display the number of nodes discovered")


def list_nodes(args):
    with cli_node(args) as node:
        discover(node, args)
        names = node_names(node, include_hidden=args.all)
    if args.count_nodes:
        print(len(names))
    elif names:
        if len(set(names)) < len(names):
            print("WARNING: Be aware that there are nodes in the graph that share an exact "
                  "name, which can have unintended side effects.", file=sys.stderr)
        print(*names, sep="\n")


def add_info_arguments(parser) -> None:
    add_discovery_arguments(parser)
    parser.add_argument("node_name", help="Node name to request information")
    parser.add_argument("--include-hidden", action="store_true",
                        help="Display hidden topics, services, and actions as well")


def _is_hidden(name: str) -> bool:
    return any(part.startswith(HIDDEN_NODE_PREFIX) for part in name.split("/"))


def _section(title: str, names_and_types, include_hidden: bool) -> None:
    print(f"  {title}:")
    print(*[f"    {name}: {', '.join(types)}" for name, types in sorted(names_and_types)
            if include_hidden or not _is_hidden(name)], sep="\n")


def info(args):
    full_name = absolute_node_name(args.node_name)
    with cli_node(args) as node:
        if not find_node(node, full_name, max(args.spin_time, LOOKUP_TIMEOUT),
                         args.include_hidden):
            return f"Unable to find node '{args.node_name}'"
        discover(node, args)  # its endpoints may come a moment after the node
        count = node_names(node, args.include_hidden).count(full_name)
        if count > 1:
            print(NONUNIQUE_WARNING.format(count=count, name=full_name), file=sys.stderr)
        name, namespace = split_node_name(full_name)
        print(full_name)
        hidden = args.include_hidden
        _section("Subscribers", node.get_subscriber_names_and_types_by_node(name, namespace),
                 hidden)
        _section("Publishers", node.get_publisher_names_and_types_by_node(name, namespace),
                 hidden)
        _section("Service Servers", node.get_service_names_and_types_by_node(name, namespace),
                 hidden)
        _section("Service Clients", node.get_client_names_and_types_by_node(name, namespace),
                 hidden)
        _section("Action Servers",
                 get_action_server_names_and_types_by_node(node, name, namespace), hidden)
        _section("Action Clients",
                 get_action_client_names_and_types_by_node(node, name, namespace), hidden)


VERBS = {
    "info": Verb("Output information about a node", add_info_arguments, info),
    "list": Verb("Output a list of available nodes", add_list_arguments, list_nodes),
}
