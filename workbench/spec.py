"""Pipeline specs: YAML files validated by pydantic, with every error placed at ``file:line``.

A spec names its inputs, its nodes (``id``, ``plugin``, ``in: {port: node.port}``, ``params``) and what
to record. ``extends: base.yaml`` starts from another spec: a node entry whose id exists in the base merges
its ``in`` and ``params`` into the base node's, or, when it names another plugin, replaces the node
(that plugin has its own ports and params); new ids are appended; ``remove`` drops ids.
String params may say ``${input.NAME}``; ``--set NODE.PARAM=VALUE`` overrides a param from the CLI.
"""

from __future__ import annotations

import copy
import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from workbench.errors import SpecError

_ID = r"^[A-Za-z_][A-Za-z0-9_\-]*$"
_INPUT_REF = re.compile(r"\$\{input\.([A-Za-z_][A-Za-z0-9_]*)\}")


class InputDecl(BaseModel):
    """A declared pipeline input, bound by ``--input`` (the first one) or ``--input NAME=PATH``."""

    model_config = ConfigDict(extra="forbid")
    doc: str = ""
    default: str | None = None


class RecordDecl(BaseModel):
    """What to record: ``path`` of the MCAP file and the topic patterns (fnmatch) to keep."""

    model_config = ConfigDict(extra="forbid")
    path: str | None = None
    channels: list[str] = Field(default_factory=lambda: ["*"])
    timings: bool = True


class NodeDecl(BaseModel):
    """One node of a spec. In a spec that ``extends`` another, ``plugin`` may be omitted."""

    model_config = ConfigDict(extra="forbid", populate_by_name=True)
    id: str = Field(pattern=_ID)
    plugin: str | None = None
    inputs: dict[str, str] = Field(default_factory=dict, alias="in")
    params: dict[str, Any] = Field(default_factory=dict)


class PipelineFile(BaseModel):
    """The shape of a pipeline YAML file (its JSON Schema is ``schemas/pipeline.schema.json``)."""

    model_config = ConfigDict(extra="forbid", title="workbench.Pipeline")
    name: str | None = None
    description: str = ""
    extends: str | None = None
    inputs: dict[str, InputDecl | str] = Field(default_factory=dict)
    nodes: list[NodeDecl] = Field(default_factory=list)
    remove: list[str] = Field(default_factory=list)
    record: RecordDecl | None = None


@dataclass
class NodeSpec:
    """A resolved node: plugin known, edges ``port -> (node_id, port)``, params as written."""

    id: str
    plugin: str
    inputs: dict[str, str]
    params: dict[str, Any]


@dataclass
class Spec:
    """A resolved pipeline: ``extends`` applied, inputs known. ``where`` places fields in files."""

    name: str
    description: str
    path: Path
    inputs: dict[str, InputDecl]
    nodes: list[NodeSpec]
    record: RecordDecl
    origins: dict[tuple[str, ...], str] = field(default_factory=dict)
    text: str = ""

    def node(self, node_id: str) -> NodeSpec:
        for node in self.nodes:
            if node.id == node_id:
                return node
        raise KeyError(node_id)

    def where(self, node_id: str | None = None, *fields: str) -> str:
        """``file:line`` of the most specific known place of ``node_id`` / ``fields``."""
        key: tuple[str, ...] = (node_id, *fields) if node_id else tuple(fields)
        while key:
            if key in self.origins:
                return self.origins[key]
            key = key[:-1]
        return str(self.path)

    def to_yaml(self) -> str:
        """The resolved spec as YAML (embedded in recordings as ``pipeline.yaml``)."""
        data = {
            "name": self.name,
            "description": self.description,
            "inputs": {k: v.model_dump(exclude_defaults=True) for k, v in self.inputs.items()},
            "nodes": [
                {"id": n.id, "plugin": n.plugin, "in": dict(n.inputs), "params": n.params}
                for n in self.nodes
            ],
            "record": self.record.model_dump(),
        }
        return yaml.safe_dump(data, sort_keys=False)


def _line_map(node: yaml.Node, path: tuple[Any, ...] = ()) -> dict[tuple[Any, ...], int]:
    """1-based line of every mapping key and sequence item of a composed YAML document."""
    lines = {path: node.start_mark.line + 1}
    if isinstance(node, yaml.MappingNode):
        for key, value in node.value:
            sub = (*path, key.value)
            lines.update(_line_map(value, sub))
            lines[sub] = key.start_mark.line + 1
    elif isinstance(node, yaml.SequenceNode):
        for index, item in enumerate(node.value):
            lines.update(_line_map(item, (*path, index)))
    return lines


def _read_yaml(path: Path) -> tuple[Any, dict[tuple[Any, ...], int], str]:
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise SpecError("spec file not found", where=str(path)) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise SpecError(f"cannot read spec file: {exc}", where=str(path)) from None
    try:
        composed = yaml.compose(text, Loader=yaml.SafeLoader)
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"{path}:{mark.line + 1}" if mark is not None else str(path)
        problem = getattr(exc, "problem", None) or str(exc)
        raise SpecError(f"malformed YAML: {problem}", where=where) from None
    lines = _line_map(composed) if composed is not None else {}
    return data, lines, text


def _describe_error(err: Mapping[str, Any]) -> str:
    message = str(err["msg"])
    message = message[0].lower() + message[1:] if message else message
    if err["type"] in ("missing", "extra_forbidden"):
        return message
    return f"{message} (got {err['input']!r})"


def _parse_file(path: Path) -> tuple[PipelineFile, dict[tuple[Any, ...], int], str]:
    data, lines, text = _read_yaml(path)
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise SpecError(
            f"a pipeline spec must be a mapping with 'nodes', got {type(data).__name__}",
            where=f"{path}:1",
        )
    try:
        return PipelineFile.model_validate(data), lines, text
    except ValidationError as exc:
        err = exc.errors()[0]
        loc = tuple(err["loc"])
        line = next((lines[loc[:n]] for n in range(len(loc), 0, -1) if loc[:n] in lines), 1)
        node = None
        if len(loc) >= 2 and loc[0] == "nodes" and isinstance(loc[1], int):
            raw = data.get("nodes", [])
            if loc[1] < len(raw) and isinstance(raw[loc[1]], dict):
                node = raw[loc[1]].get("id")
        dotted = ".".join(str(p) for p in loc[2:] if not isinstance(p, int)) if node else ".".join(
            str(p) for p in loc
        )
        field_name = f"field '{dotted}'" if dotted else None
        raise SpecError(_describe_error(err), where=f"{path}:{line}", node=node, field=field_name) from None


def load_spec(path: str | Path, _chain: tuple[Path, ...] = ()) -> Spec:
    """Load a spec file, applying ``extends`` recursively. Raises :class:`SpecError`."""
    path = Path(path)
    if path.resolve() in _chain:
        raise SpecError("'extends' loops back to this file", where=str(path))
    raw, lines, text = _parse_file(path)
    return _resolve(raw, lines, path, text, _chain)


def _resolve(
    raw: PipelineFile,
    lines: Mapping[tuple[Any, ...], int],
    path: Path,
    text: str,
    chain: tuple[Path, ...],
    prefix: tuple[Any, ...] = (),
) -> Spec:
    def at(*key: Any) -> str:
        return f"{path}:{lines.get((*prefix, *key), lines.get(prefix, 1))}"

    if raw.extends:
        base = load_spec(path.parent / raw.extends, (*chain, path.resolve()))
        nodes = {n.id: copy.deepcopy(n) for n in base.nodes}
        order = [n.id for n in base.nodes]
        origins = dict(base.origins)
        inputs = dict(base.inputs)
        record = base.record
        name, description = base.name, base.description
    else:
        nodes, order, origins, inputs = {}, [], {}, {}
        record = RecordDecl()
        name, description = path.stem, ""
    name = raw.name or (path.stem if raw.extends else name)
    description = raw.description or description
    for key, declared in raw.inputs.items():
        inputs[key] = declared if isinstance(declared, InputDecl) else InputDecl(doc=declared)
    if raw.record is not None:
        record = raw.record
    for node_id in raw.remove:
        if node_id not in nodes:
            raise SpecError(f"'remove' names no node of the base spec: '{node_id}'", where=at("remove"))
        del nodes[node_id]
        order.remove(node_id)
    seen: set[str] = set()
    for index, decl in enumerate(raw.nodes):
        if decl.id in seen:
            raise SpecError("duplicate node id", where=at("nodes", index, "id"), node=decl.id)
        seen.add(decl.id)
        origins[(decl.id,)] = at("nodes", index)
        if decl.id in nodes:
            target = nodes[decl.id]
            if decl.plugin and decl.plugin != target.plugin:  # another plugin: its own ports and params
                target.plugin, target.inputs, target.params = decl.plugin, {}, {}
                origins = {k: v for k, v in origins.items() if k[:1] != (decl.id,) or len(k) == 1}
            target.inputs.update(decl.inputs)
            target.params.update(decl.params)
        else:
            if decl.plugin is None:
                raise SpecError("field 'plugin' is required", where=at("nodes", index), node=decl.id)
            nodes[decl.id] = NodeSpec(decl.id, decl.plugin, dict(decl.inputs), dict(decl.params))
            order.append(decl.id)
        if decl.plugin:
            origins[(decl.id, "plugin")] = at("nodes", index, "plugin")
        for port in decl.inputs:
            origins[(decl.id, "in", port)] = at("nodes", index, "in", port)
        for param in decl.params:
            origins[(decl.id, "params", param)] = at("nodes", index, "params", param)
    return Spec(
        name=name, description=description, path=path, inputs=inputs,
        nodes=[nodes[i] for i in order], record=record, origins=origins, text=text,
    )


class VariantDecl(BaseModel):
    """One variant of an A/B spec: overrides of the base, as in a spec that ``extends`` it."""

    model_config = ConfigDict(extra="forbid")
    description: str = ""
    nodes: list[NodeDecl] = Field(default_factory=list)
    remove: list[str] = Field(default_factory=list)


class VariantsFile(BaseModel):
    """An A/B spec: a ``base`` spec and named ``variants`` of it, run together and compared."""

    model_config = ConfigDict(extra="forbid", title="workbench.Variants")
    name: str | None = None
    description: str = ""
    base: str
    variants: dict[str, VariantDecl] = Field(min_length=1)


def is_variants_file(path: str | Path) -> bool:
    """Whether ``path`` is an A/B spec (has ``variants:``) rather than a pipeline spec."""
    data, _, _ = _read_yaml(Path(path))
    return isinstance(data, dict) and "variants" in data


def load_variants(path: str | Path) -> list[Spec]:
    """The specs of an A/B file, one per variant, each named ``<name>/<variant>``."""
    path = Path(path)
    data, lines, text = _read_yaml(path)
    try:
        ab = VariantsFile.model_validate(data)
    except ValidationError as exc:
        err = exc.errors()[0]
        loc = tuple(err["loc"])
        line = next((lines[loc[:n]] for n in range(len(loc), 0, -1) if loc[:n] in lines), 1)
        dotted = ".".join(str(p) for p in loc)
        raise SpecError(_describe_error(err), where=f"{path}:{line}", field=f"field '{dotted}'") from None
    name = ab.name or path.stem
    specs = []
    for variant, decl in ab.variants.items():
        raw = PipelineFile(
            name=f"{name}/{variant}", description=decl.description or ab.description,
            extends=ab.base, nodes=decl.nodes, remove=decl.remove,
        )
        specs.append(_resolve(raw, lines, path, text, (), prefix=("variants", variant)))
    return specs


def sweep_axes(spec: Spec, accepts: Callable[[str, str, Any], bool]) -> dict[tuple[str, str], list[Any]]:
    """The params given as lists of values to sweep over.

    A list is a sweep when the param does not take the list as its value but takes each element;
    ``accepts(node_id, param, value)`` says whether a value is valid for a param.
    """
    axes: dict[tuple[str, str], list[Any]] = {}
    for node in spec.nodes:
        for param, value in node.params.items():
            if (
                isinstance(value, list) and value
                and not accepts(node.id, param, value)
                and all(accepts(node.id, param, v) for v in value)
            ):
                axes[(node.id, param)] = value
    return axes


def expand_sweep(spec: Spec, axes: Mapping[tuple[str, str], Sequence[Any]]) -> list[tuple[dict[str, Any], Spec]]:
    """One spec per point of the sweep grid, named ``<name>[node.param=value,...]``."""
    points: list[dict[tuple[str, str], Any]] = [{}]
    for axis, values in axes.items():
        points = [{**p, axis: v} for p in points for v in values]
    expanded = []
    for point in points:
        variant = copy.deepcopy(spec)
        for (node_id, param), value in point.items():
            variant.node(node_id).params[param] = value
        labels = {f"{n}.{p}": v for (n, p), v in point.items()}
        if labels:
            variant.name = f"{spec.name}[{','.join(f'{k}={v}' for k, v in labels.items())}]"
        expanded.append((labels, variant))
    return expanded


def bind_inputs(spec: Spec, given: Mapping[str, str]) -> dict[str, str]:
    """Resolve the spec's inputs from ``given`` (name -> path) and their defaults."""
    bound = {k: v.default for k, v in spec.inputs.items() if v.default is not None}
    for key, value in given.items():
        if key not in spec.inputs and key != "truth":
            known = ", ".join(spec.inputs) or "none"
            raise SpecError(f"--input names an undeclared input '{key}' (declared: {known})", where=str(spec.path))
        bound[key] = value
    return bound


def substitute_inputs(spec: Spec, inputs: Mapping[str, str]) -> Spec:
    """A copy of ``spec`` with every ``${input.NAME}`` in string params replaced."""

    def replace(node_id: str, param: str, value: Any) -> Any:
        if isinstance(value, str):
            def one(match: re.Match[str]) -> str:
                key = match.group(1)
                if key not in inputs:
                    raise SpecError(
                        f"refers to input '{key}', which was not given (pass --input)",
                        where=spec.where(node_id, "params", param), node=node_id, field=f"param '{param}'",
                    )
                return inputs[key]
            return _INPUT_REF.sub(one, value)
        if isinstance(value, list):
            return [replace(node_id, param, v) for v in value]
        if isinstance(value, dict):
            return {k: replace(node_id, param, v) for k, v in value.items()}
        return value

    resolved = copy.deepcopy(spec)
    for node in resolved.nodes:
        node.params = {k: replace(node.id, k, v) for k, v in node.params.items()}
    return resolved


def apply_overrides(spec: Spec, overrides: Sequence[str]) -> Spec:
    """Apply ``NODE.PARAM=VALUE`` overrides (VALUE parsed as YAML, so ``7`` is an int)."""
    resolved = copy.deepcopy(spec)
    for item in overrides:
        target, sep, text = item.partition("=")
        node_id, dot, param = target.partition(".")
        if not sep or not dot or not node_id or not param:
            raise SpecError(f"--set expects NODE.PARAM=VALUE, got '{item}'")
        try:
            node = resolved.node(node_id)
        except KeyError:
            known = ", ".join(n.id for n in resolved.nodes)
            raise SpecError(f"--set {item}: no node '{node_id}' in the spec (nodes: {known})", where=str(spec.path)) from None
        try:
            value = yaml.safe_load(text) if text else ""
        except yaml.YAMLError:
            value = text
        node.params[param] = value
        resolved.origins[(node_id, "params", param)] = f"--set {item}"
    return resolved
