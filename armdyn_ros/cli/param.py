"""``armdyn param list|get|set NODE [NAME [VALUE]]``: parameters of any running node.

Through rclpy's standard parameter services of NODE (a fully qualified name,
e.g. ``/armdyn``): ``<node>/list_parameters``, ``/get_parameters``,
``/describe_parameters``, ``/set_parameters`` (rcl_interfaces/srv/...).

* ``list`` prints the names, one per line, sorted;
* ``get`` prints the value: a string as it is, anything else as YAML flow
  (``[0.0, 0.0, -9.81]``, ``0.5``, ``true``);
* ``set`` parses VALUE as YAML (``0.5``, ``[0,0,-9.81]``, ``true``, a bare
  word is a string) and converts it to the parameter's declared type from its
  descriptor (an integer for a double, ``[0,0,-9.81]`` for a double array),
  so a value is never refused for being typed ``1`` instead of ``1.0``;
  a parameter with dynamic typing takes the YAML's own type.

Exit codes: 0 done; 1 the node refused the value (its reason is printed) or
the parameter is not declared; 2 VALUE does not fit the declared type;
3 the node (its parameter services) not found or silent within ``--timeout``.
"""

from __future__ import annotations

import argparse
import math

import yaml

#: rcl_interfaces/msg/ParameterType values (kept here so that parsing needs no ROS import)
NOT_SET, BOOL, INTEGER, DOUBLE, STRING, BYTE_ARRAY, BOOL_ARRAY, INTEGER_ARRAY, DOUBLE_ARRAY, \
    STRING_ARRAY = range(10)
TYPE_NAMES = {NOT_SET: "not set", BOOL: "bool", INTEGER: "integer", DOUBLE: "double",
              STRING: "string", BYTE_ARRAY: "byte[]", BOOL_ARRAY: "bool[]",
              INTEGER_ARRAY: "integer[]", DOUBLE_ARRAY: "double[]", STRING_ARRAY: "string[]"}
#: ParameterValue field of each type
FIELDS = {BOOL: "bool_value", INTEGER: "integer_value", DOUBLE: "double_value",
          STRING: "string_value", BYTE_ARRAY: "byte_array_value", BOOL_ARRAY: "bool_array_value",
          INTEGER_ARRAY: "integer_array_value", DOUBLE_ARRAY: "double_array_value",
          STRING_ARRAY: "string_array_value"}


def add_parser(sub) -> argparse.ArgumentParser:
    """The ``param`` subcommand on ``sub`` (argparse subparsers)."""
    param = sub.add_parser("param", help="list, get or set the parameters of a running node")
    verbs = param.add_subparsers(dest="verb", required=True)
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("node", help="fully qualified node name, e.g. /armdyn")
    common.add_argument("--timeout", type=float, default=10.0,
                        help="seconds to wait for the node and its answer (default 10)")
    verbs.add_parser("list", parents=[common], help="names of the node's parameters")
    get = verbs.add_parser("get", parents=[common], help="the value of one parameter")
    get.add_argument("name")
    put = verbs.add_parser("set", parents=[common], help="set one parameter (VALUE as YAML)")
    put.add_argument("name")
    put.add_argument("value", help="YAML: 0.5, [0, 0, -9.81], true, or a string")
    return param


# ------------------------------------------------------------- conversions
def _scalar(value, kind: int, what: str):
    if kind == BOOL and isinstance(value, bool):
        return value
    if kind == INTEGER and not isinstance(value, bool):
        if isinstance(value, int):
            return value
        if isinstance(value, float) and value.is_integer():
            return int(value)
    if kind == DOUBLE and isinstance(value, (int, float)) and not isinstance(value, bool):
        return float(value)
    if kind == STRING and isinstance(value, str):
        return value
    raise ValueError(f"{what}: expected a {TYPE_NAMES[kind]}, got {value!r}")


def parse_value(text: str, kind: int, dynamic: bool = False, what: str = "VALUE"):
    """``text`` (YAML) as a Python value of parameter type ``kind``; ``ValueError`` naming the type.

    A string parameter takes ``text`` itself when the YAML is not a string
    (``set /n frame 1`` sets ``"1"``).  With ``dynamic`` (dynamic typing) the
    YAML's own type is kept.
    """
    try:
        value = yaml.safe_load(text)
    except yaml.YAMLError:
        value = text
    if value is None:
        value = text
    if dynamic:
        return value
    if kind == STRING:
        return value if isinstance(value, str) else text
    if kind in (BOOL, INTEGER, DOUBLE):
        return _scalar(value, kind, what)
    element = {BOOL_ARRAY: BOOL, INTEGER_ARRAY: INTEGER, DOUBLE_ARRAY: DOUBLE,
               STRING_ARRAY: STRING, BYTE_ARRAY: INTEGER}.get(kind)
    if element is None:
        raise ValueError(f"{what}: parameter type {kind} cannot be set from the command line")
    if not isinstance(value, list):
        raise ValueError(f"{what}: expected a {TYPE_NAMES[kind]} such as [1, 2], got {text!r}")
    if element == STRING:
        return [v if isinstance(v, str) else yaml.safe_dump(v).strip().removesuffix("...").strip()
                for v in value]
    return [_scalar(v, element, f"{what}[{k}]") for k, v in enumerate(value)]


def python_type(value) -> int:
    """The parameter type of a YAML value (for dynamic typing)."""
    if isinstance(value, bool):
        return BOOL
    if isinstance(value, int):
        return INTEGER
    if isinstance(value, float):
        return DOUBLE
    if isinstance(value, str):
        return STRING
    if isinstance(value, list):
        for kind, element in ((BOOL_ARRAY, bool), (INTEGER_ARRAY, int), (DOUBLE_ARRAY, (int, float)),
                              (STRING_ARRAY, str)):
            if all(isinstance(v, element) and (element is bool or not isinstance(v, bool))
                   for v in value):
                return kind
    raise ValueError(f"VALUE: {value!r} is not a parameter value (scalar or flat list)")


def format_value(value) -> str:
    """A parameter value for printing: strings as they are, the rest as YAML flow."""
    if isinstance(value, str):
        return value
    if isinstance(value, float):
        return repr(value) if math.isfinite(value) else str(value)
    return yaml.safe_dump(value, default_flow_style=True, width=1 << 20).strip().removesuffix(
        "...").strip()


def value_msg(value, kind: int):
    from rcl_interfaces.msg import ParameterValue
    msg = ParameterValue(type=kind)
    setattr(msg, FIELDS[kind], value)
    return msg


def value_from_msg(msg):
    from rclpy.parameter import parameter_value_to_python
    value = parameter_value_to_python(msg)
    return list(value) if isinstance(value, tuple) else value


# ----------------------------------------------------------------- command
class _Remote:
    """The parameter services of one node, through a ``client.Session``."""

    def __init__(self, session, node: str):
        self.session = session
        self.node = node

    def call(self, srv_type, suffix: str, request):
        from .client import EXIT_UNAVAILABLE, ClientError
        try:
            return self.session.call(srv_type, f"{self.node}/{suffix}", request)
        except ClientError as exc:
            if exc.code != EXIT_UNAVAILABLE:
                raise
            nodes = sorted(f"{ns.rstrip('/')}/{name}"
                           for name, ns in self.session.node.get_node_names_and_namespaces()
                           if not name.startswith("armdyn_cli_"))
            listed = f"; nodes on the graph: {', '.join(nodes)}" if nodes else \
                "; no other node on the graph (same ROS_DOMAIN_ID?)"
            raise ClientError(EXIT_UNAVAILABLE, f"node {self.node}: its parameter service "
                              f"{suffix} did not answer within {self.session.timeout:g} s"
                              f"{listed}") from None

    def describe(self, name: str):
        """The descriptor of ``name``; None when it is not declared (rclpy answers none)."""
        from rcl_interfaces.srv import DescribeParameters
        found = self.call(DescribeParameters, "describe_parameters",
                          DescribeParameters.Request(names=[name])).descriptors
        return found[0] if found and found[0].type != NOT_SET else None


def run(args, started: float | None = None) -> int:
    """``armdyn param ...``; prints to stdout, reasons to stderr; returns the exit code."""
    import sys

    from rcl_interfaces.srv import GetParameters, ListParameters, SetParameters
    from rcl_interfaces.msg import Parameter as ParameterMsg

    from .client import EXIT_FAILED, EXIT_INPUT, EXIT_OK, Session, node_path
    node = node_path(args.node)
    what = f"armdyn param {args.verb}"
    with Session(args.timeout, started=started) as session:
        remote = _Remote(session, node)
        if args.verb == "list":
            names = remote.call(ListParameters, "list_parameters", ListParameters.Request()).result.names
            sys.stdout.write("".join(f"{n}\n" for n in sorted(names)))
            return EXIT_OK
        if args.verb == "get":
            values = remote.call(GetParameters, "get_parameters",
                                 GetParameters.Request(names=[args.name])).values
            if not values or values[0].type == NOT_SET:
                print(f"{what}: parameter {args.name} is not set on {node}", file=sys.stderr)
                return EXIT_FAILED
            sys.stdout.write(format_value(value_from_msg(values[0])) + "\n")
            return EXIT_OK
        descriptor = remote.describe(args.name)
        if descriptor is None:
            print(f"{what}: parameter {args.name} is not declared on {node}", file=sys.stderr)
            return EXIT_FAILED
        try:
            value = parse_value(args.value, descriptor.type, descriptor.dynamic_typing,
                                f"{args.name} ({TYPE_NAMES.get(descriptor.type, '?')})")
            kind = python_type(value) if descriptor.dynamic_typing else descriptor.type
        except ValueError as exc:
            print(f"{what}: {exc}", file=sys.stderr)
            return EXIT_INPUT
        request = SetParameters.Request(parameters=[ParameterMsg(name=args.name,
                                                                 value=value_msg(value, kind))])
        result = remote.call(SetParameters, "set_parameters", request).results[0]
        if not result.successful:
            print(f"{what}: {node} refused {args.name} = {format_value(value)}: "
                  f"{result.reason or '(no reason given)'}", file=sys.stderr)
            return EXIT_FAILED
        print(f"{args.name}: {format_value(value)}")
        return EXIT_OK
