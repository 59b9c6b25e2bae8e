"""The ``depthpuppet`` command: launch, run, topic, node, keys — and the bag, rig and oni verbs
that their packages register."""

from __future__ import annotations

import argparse
import importlib
import json
import re
import sys

from nodes.errors import UserError

#: packages that add verbs: each has ``register(subparsers)``
# Modules that add verbs (each has ``register(subparsers)``); a missing one is skipped.
VERB_MODULES = ("nodes.bag.cli", "nodes.sensor.cli", "nodes.rig.cli", "nodes.export.cli",
                "nodes.tracker.cli")



def default_node_name(node_type: str) -> str:
    """A registered type names its node (``skin``); ``pkg.mod:TalkerNode`` gives ``talker_node``."""
    if ":" not in node_type:
        return node_type
    cls = node_type.rpartition(":")[2]
    return re.sub(r"(?<!^)(?=[A-Z])", "_", cls).lower()

def _cmd_launch(args) -> int:
    from nodes.runtime.launch import Launcher, load_launch
    overrides = {}
    for item in args.args:
        name, sep, value = item.partition(":=")
        if not sep or not name:
            raise UserError(f"launch argument '{item}': expected name:=value")
        overrides[name] = value
    desc = load_launch(args.file, overrides)
    if args.check:
        for n in desc.nodes:
            print(f"{n.name}: {n.node_type} {json.dumps(n.params)}")
        return 0
    return Launcher(desc).run()


def _cmd_run(args) -> int:
    from nodes.runtime.params import parse_assignments
    from nodes.runtime.registry import load_node_class
    cls = load_node_class(args.node)
    if args.help_node:
        print(f"{args.node}: {(cls.__doc__ or '').strip()}\n\nparameters:")
        for p in cls.parameters:
            default = "(required)" if p.required else f"= {p.default!r}"
            print(f"  {p.name}: {p.expected()} {default}  {p.description}")
        return 0
    params = {}
    if args.params_json:
        params.update(json.loads(args.params_json))
    name = args.name or default_node_name(args.node)
    params.update(parse_assignments(cls.parameters, args.param, f"node '{name}'"))
    remap = {}
    for item in args.remap:
        a, sep, b = item.partition(":=")
        if not sep:
            raise UserError(f"--remap '{item}': expected FROM:=TO")
        remap[a] = b
    node = cls(name=name, params=params, remap=remap, node_type=args.node)
    return node.run()


def _cmd_topic(args) -> int:
    from nodes.runtime import tools
    if args.topic_cmd == "list":
        return tools.topic_list(args.verbose)
    if args.topic_cmd == "echo":
        return tools.topic_echo(args.topic, args.count, args.full)
    if args.topic_cmd == "hz":
        return tools.topic_hz(args.topic, args.window)
    return tools.topic_info(args.topic)


def _cmd_node(args) -> int:
    from nodes.runtime import tools
    return tools.node_list(args.verbose)


def _cmd_keys(args) -> int:
    from nodes.runtime.transport import write_curve_keys
    write_curve_keys(args.file)
    print(f"wrote {args.file}; give it to every node of the graph with DEPTHPUPPET_CURVE_KEYS={args.file}")
    return 0


#: verbs of the runtime itself: a command line starting with one of these needs no verb modules
CORE_COMMANDS = {"launch", "run", "topic", "node", "keys"}


def build_parser(with_verbs: bool = True) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="depthpuppet", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("launch", help="run a graph from a YAML launch file")
    p.add_argument("file", help="launch file, e.g. launch/demo.yaml")
    p.add_argument("args", nargs="*", metavar="name:=value", help="override launch args")
    p.add_argument("--check", action="store_true", help="validate and print the nodes; start nothing")
    p.set_defaults(func=_cmd_launch)

    p = sub.add_parser("run", help="run one node")
    p.add_argument("node", help="node type (see 'depthpuppet node types') or module:Class")
    p.add_argument("--name", help="node name (default: the type; for module:Class the class in snake_case)")
    p.add_argument("--param", "-p", action="append", default=[], metavar="KEY=VALUE")
    p.add_argument("--remap", "-r", action="append", default=[], metavar="FROM:=TO")
    p.add_argument("--params-json", help=argparse.SUPPRESS)
    p.add_argument("--help-node", action="store_true", help="describe the node's parameters and exit")
    p.set_defaults(func=_cmd_run)

    p = sub.add_parser("topic", help="inspect topics of the running graph")
    tsub = p.add_subparsers(dest="topic_cmd", required=True, metavar="list|echo|hz|info")
    t = tsub.add_parser("list", help="topics with publishers or subscribers")
    t.add_argument("-v", "--verbose", action="store_true")
    t = tsub.add_parser("echo", help="print messages of a topic")
    t.add_argument("topic")
    t.add_argument("-n", "--count", type=int, default=0, help="stop after N messages")
    t.add_argument("--full", action="store_true", help="print whole arrays")
    t = tsub.add_parser("hz", help="measure the rate of a topic")
    t.add_argument("topic")
    t.add_argument("-w", "--window", type=int, default=100)
    t = tsub.add_parser("info", help="type, schema, publishers and subscribers of a topic")
    t.add_argument("topic")
    p.set_defaults(func=_cmd_topic)

    p = sub.add_parser("node", help="inspect nodes of the running graph")
    nsub = p.add_subparsers(dest="node_cmd", required=True, metavar="list|types")
    n = nsub.add_parser("list", help="running nodes")
    n.add_argument("-v", "--verbose", action="store_true")
    n.set_defaults(func=_cmd_node)
    n = nsub.add_parser("types", help="node types a launch file can use")
    n.set_defaults(func=lambda a: _print_types())

    p = sub.add_parser("keys", help="CURVE keys for a graph that crosses hosts")
    ksub = p.add_subparsers(dest="keys_cmd", required=True, metavar="generate")
    k = ksub.add_parser("generate", help="write a new key file (mode 0600)")
    k.add_argument("file")
    k.set_defaults(func=_cmd_keys)

    for name in VERB_MODULES if with_verbs else ():
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as e:
            if e.name and name.startswith(e.name):
                continue  # that package is not installed in this build
            raise
        module.register(sub)
    return parser


def _print_types() -> int:
    from nodes.runtime.registry import node_types
    for name, target in sorted(node_types().items()):
        print(f"{name:16} {target}")
    return 0


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    # every node process starts through here: skip importing the bag/rig/oni verbs it won't use
    parser = build_parser(with_verbs=not (argv and argv[0] in CORE_COMMANDS))
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except UserError as e:
        print(f"depthpuppet: {e}", file=sys.stderr)
        return e.exit_code
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:
        return 0


if __name__ == "__main__":
    sys.exit(main())
