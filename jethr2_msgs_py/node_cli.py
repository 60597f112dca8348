"""A node executable's command line, read before anything starts. No ROS here.

`NODE -h` / `--help` prints what the node does, its parameters (default, unit, range) and
its topics and services, and exits 0; an argument the node does not take, an unknown
parameter, a value of the wrong type or out of its range, or a params file that cannot be
read is an error with its reason, exit 2. Either way no node is created and no device is
opened: run_nodes asks this first.

The ROS arguments follow rcl's syntax: after `--ros-args`, up to a lone `--`, `-p NAME:=VALUE`
(`NODE:NAME:=VALUE` for one node of a composition), `--params-file FILE`, `-r FROM:=TO`,
`--log-level [LOGGER:=]LEVEL`, `-e ENCLAVE` and the logging switches.
"""
from __future__ import annotations

import textwrap
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from jethr2_msgs_py.params import SCHEDULING_PARAMETERS, ParamSpec

HELP = ('-h', '--help')
# rclcpp and rclpy declare these on every node
STANDARD_PARAMETERS = ('use_sim_time', 'start_type_description_service')
_WITH_VALUE = {'-p', '--param', '-r', '--remap', '--params-file', '--log-level', '-e',
               '--enclave', '--log-file-name', '--log-config-file'}
_SWITCHES = {'--enable-rosout-logs', '--disable-rosout-logs', '--enable-stdout-logs',
             '--disable-stdout-logs', '--enable-external-lib-logs', '--disable-external-lib-logs'}


@dataclass(frozen=True)
class NodeInfo:
    """What a node executable tells about itself: its name, what it does (a paragraph),
    its parameters, and its topics and services as (name, type, what for)."""
    name: str
    summary: str
    parameters: Sequence[ParamSpec]
    publishes: Sequence[tuple[str, str, str]] = ()
    subscribes: Sequence[tuple[str, str, str]] = ()
    services: Sequence[tuple[str, str, str]] = ()

    @property
    def specs(self) -> dict[str, ParamSpec]:
        return {spec.name: spec for spec in (*self.parameters, *SCHEDULING_PARAMETERS)}


class ArgumentError(ValueError):
    pass


def _range(spec: ParamSpec) -> str:
    if spec.choices:
        return 'one of ' + ', '.join(map(str, spec.choices))
    if spec.min is not None or spec.max is not None:
        return f'{spec.min} … {spec.max}'
    return ''


def help_text(nodes: Sequence[NodeInfo], program: str,
              own_options: Mapping[str, str] | None = None) -> str:
    """own_options: {option: what it does} of the options (each with a value) that the
    program itself takes."""
    prefixed = len(nodes) > 1
    own = ''.join(f' [{option} VALUE]' for option in own_options or {})
    lines = [f'usage: {program} [-h]{own} [--ros-args [-p {"NODE:" if prefixed else ""}NAME:=VALUE ...] '
             '[--params-file FILE] ...]', '']
    lines += [f'  {option} VALUE: {what}' for option, what in (own_options or {}).items()]
    if own_options:
        lines.append('')
    for info in nodes:
        lines += [f'{info.name}: {info.summary}' if not prefixed else f'== {info.name}: {info.summary}', '']
        for title, endpoints in (('publishes', info.publishes), ('subscribes', info.subscribes),
                                 ('services', info.services)):
            if endpoints:
                lines.append(f'{title}:')
                lines += [f'  {name} ({kind}): {what}' for name, kind, what in endpoints]
        lines += ['', 'parameters (-p NAME:=VALUE; default, unit, range):']
        for spec in info.specs.values():
            unit = f' [{spec.unit}]' if spec.unit else ''
            allowed = _range(spec)
            head = f'  {spec.name} = {spec.default!r}{unit}' + (f'  ({allowed})' if allowed else '')
            lines.append(head)
            lines += textwrap.wrap(spec.description, 88, initial_indent='      ',
                                   subsequent_indent='      ')
        lines.append('')
    return '\n'.join(lines)


def split_arguments(argv: Sequence[str]) -> tuple[list[str], list[list[str]]]:
    """(the arguments outside --ros-args, the ROS arguments as [flag, value?] items)."""
    plain: list[str] = []
    ros: list[list[str]] = []
    i, inside = 0, False
    while i < len(argv):
        token = argv[i]
        if token == '--ros-args':
            inside = True
        elif inside and token == '--':
            inside = False
        elif not inside:
            plain.append(token)
        elif token in _SWITCHES:
            ros.append([token])
        elif token in _WITH_VALUE:
            if i + 1 >= len(argv):
                raise ArgumentError(f'{token} needs a value')
            ros.append([token, argv[i + 1]])
            i += 1
        else:
            raise ArgumentError(f'unknown ROS argument {token!r}')
        i += 1
    return plain, ros


def _convert(spec: ParamSpec, value: Any) -> Any:
    """value as the parameter's type (ROS types a parameter by its default), or why not."""
    default = spec.default
    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise ArgumentError(f'{spec.name} takes true or false, not {value!r}')
        return value
    if isinstance(default, int):
        if isinstance(value, bool) or not isinstance(value, int):
            raise ArgumentError(f'{spec.name} takes an integer, not {value!r}')
        return value
    if isinstance(default, float):
        if isinstance(value, int) and not isinstance(value, bool):
            # ROS types 1900 as an integer and refuses it for a double parameter
            raise ArgumentError(f'{spec.name} takes a floating-point number: {value}.0, not {value}')
        if not isinstance(value, float):
            raise ArgumentError(f'{spec.name} takes a floating-point number, not {value!r}')
        return value
    if isinstance(default, str):
        if not isinstance(value, str):
            return str(value)  # rcl reads an unquoted 12 as an integer; a string it is
        return value
    if isinstance(default, (list, tuple)):
        if not isinstance(value, list):
            raise ArgumentError(f'{spec.name} takes a list, not {value!r}')
        return value
    return value


def check_parameter(nodes: Sequence[NodeInfo], target: str | None, name: str, value: Any) -> None:
    """A parameter given for one node (target) or for every node that has it (None)."""
    chosen = [info for info in nodes if target in (None, info.name)]
    if target is not None and not chosen:
        raise ArgumentError(f'no node {target!r} here (the nodes: {", ".join(i.name for i in nodes)})')
    if name in STANDARD_PARAMETERS:
        return
    having = [info for info in chosen if name in info.specs]
    if not having:
        where = target or ', '.join(info.name for info in nodes)
        raise ArgumentError(f'{where} has no parameter {name!r} ({nodes[0].name} --help lists them)')
    for info in having:
        spec = info.specs[name]
        problem = spec.check(_convert(spec, value))
        if problem:
            raise ArgumentError(problem)


def _override(nodes: Sequence[NodeInfo], text: str) -> None:
    assignment, sep, raw = text.partition(':=')
    if not sep:
        raise ArgumentError(f'-p {text}: a parameter is NAME:=VALUE')
    target, _, name = assignment.rpartition(':')
    try:
        value = yaml.safe_load(raw) if raw.strip() else ''
    except yaml.YAMLError as error:
        raise ArgumentError(f'-p {text}: not a value ({error})') from None
    check_parameter(nodes, target or None, name, value)


def _params_file(nodes: Sequence[NodeInfo], path: str) -> None:
    try:
        data = yaml.safe_load(Path(path).read_text())
    except (OSError, yaml.YAMLError) as error:
        raise ArgumentError(f'--params-file {path}: {error}') from None
    if not isinstance(data, Mapping):
        raise ArgumentError(f'--params-file {path}: not a mapping of nodes to ros__parameters')
    names = {info.name for info in nodes}
    for key, entry in data.items():
        node = str(key).lstrip('/')
        if not isinstance(entry, Mapping) or not isinstance(entry.get('ros__parameters'), Mapping):
            raise ArgumentError(f'--params-file {path}: {key} has no ros__parameters')
        if node != '**' and node not in names:
            continue  # parameters of another node in a shared file
        for name, value in entry['ros__parameters'].items():
            check_parameter(nodes, None if node == '**' else node, str(name), value)


def _without_own(plain: Sequence[str], own_options: Sequence[str]) -> list[str]:
    """plain less the caller's own options, each with its value (`--opt V` or `--opt=V`)."""
    rest, skip = [], False
    for token in plain:
        if skip:
            skip = False
        elif token in own_options:
            skip = True
        elif not any(token.startswith(f'{option}=') for option in own_options):
            rest.append(token)
    return rest


def check_arguments(nodes: Sequence[NodeInfo], argv: Sequence[str],
                    own_options: Mapping[str, str] | None = None) -> tuple[int, str] | None:
    """None to go on and start; else (exit status, text for stdout (0) or stderr (2)).
    argv includes the program; own_options: the options (each with a value) that the
    caller itself takes."""
    program = Path(argv[0]).name if argv else nodes[0].name
    try:
        plain, ros = split_arguments(list(argv[1:]))
        if any(token in HELP for token in plain):
            return 0, help_text(nodes, program, own_options)
        extra = _without_own(plain, tuple(own_options or {}))
        if extra:
            raise ArgumentError(f'unknown argument {extra[0]!r} (ROS arguments go after --ros-args)')
        for item in ros:
            if item[0] in ('-p', '--param'):
                _override(nodes, item[1])
            elif item[0] == '--params-file':
                _params_file(nodes, item[1])
    except ArgumentError as error:
        return 2, f'{program}: error: {error}'
    return None
