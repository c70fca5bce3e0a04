"""Command-line pieces shared by the packages' ``ahis`` subcommands (no rclpy import: parsers stay fast)."""
from __future__ import annotations

NAMESPACE_HELP = ("the rig graph's ROS namespace (two rigs on one domain: 'up --namespace rig_a'); "
                  "default $AHIS_NAMESPACE, else the root namespace")


def add_namespace_argument(parser) -> None:
    """``--namespace NS`` on a command that starts or talks to the graph (see ahis_common.topics.graph_namespace)."""
    parser.add_argument("--namespace", default=None, metavar="NS", help=NAMESPACE_HELP)


def namespace_of(args) -> str:
    """The graph namespace a parsed command names (``/`` = root); UsageError for a name ROS refuses."""
    from ahis_common.errors import UsageError
    from ahis_common.topics import graph_namespace
    try:
        return graph_namespace(getattr(args, "namespace", None))
    except ValueError as exc:
        raise UsageError(str(exc)) from None
