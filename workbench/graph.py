"""The typed DAG built from a spec and the registry, checked before any frame flows.

It rejects unknown plugins (suggesting close names), unknown or unconnected required ports, port
type mismatches (a subtype is accepted), cycles, and invalid params. Every node gets an *identity*:
a content hash of its plugin, version, params and upstream identities, so that two specs sharing an
upstream prefix share those nodes, and a cache can skip nodes whose identity it has seen.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from typing import Any

from pydantic import BaseModel, ValidationError

from workbench.errors import SpecError
from workbench.node import Kind, Node
from workbench.plugins import Registry, unknown_name_message
from workbench.spec import Spec


@dataclass(frozen=True)
class Edge:
    """``node.port`` of the upstream output feeding one input port."""

    node: str
    port: str


@dataclass
class GraphNode:
    id: str
    plugin: str
    type: type[Node]
    params: BaseModel
    inputs: dict[str, Edge]
    version: str
    identity: str = ""
    consumers: list[tuple[str, str, str]] = field(default_factory=list)  # (node, in-port, out-port)

    @property
    def kind(self) -> Kind:
        return self.type.kind


@dataclass
class Graph:
    spec: Spec
    nodes: dict[str, GraphNode]
    order: list[str]  # topological

    def topics(self) -> dict[str, tuple[str, str]]:
        """Every output topic ``/<node>/<port>`` of the graph -> (node id, port)."""
        return {f"/{n}/{p}": (n, p) for n in self.order for p in self.nodes[n].type.outputs}


def _param_error(spec: Spec, node_id: str, exc: ValidationError) -> SpecError:
    err = exc.errors()[0]
    loc = [str(p) for p in err["loc"]]
    param = loc[0] if loc else "params"
    message = str(err["msg"])
    if message.startswith("Value error, "):
        message = message[len("Value error, "):]
    if err["type"] == "extra_forbidden":
        text = "is not a param of this plugin"
    elif err["type"] == "missing":
        text = "is required"
    else:
        text = f"{message[0].lower() + message[1:]} (got {err['input']!r})"
    return SpecError(
        text, where=spec.where(node_id, "params", param), node=node_id, field=f"param '{'.'.join(loc)}'"
    )


def validate_params(spec: Spec, node_id: str, node_type: type[Node], params: dict[str, Any]) -> BaseModel:
    try:
        return node_type.Params.model_validate(params)
    except ValidationError as exc:
        raise _param_error(spec, node_id, exc) from None


def _parse_edge(spec: Spec, node_id: str, port: str, text: str) -> Edge:
    upstream, dot, out_port = str(text).rpartition(".")
    if not dot or not upstream or not out_port:
        raise SpecError(
            f"must name an upstream output as 'node.port', got '{text}'",
            where=spec.where(node_id, "in", port), node=node_id, field=f"input '{port}'",
        )
    return Edge(upstream, out_port)


def _identity(node: GraphNode, nodes: dict[str, GraphNode]) -> str:
    upstream = {p: (nodes[e.node].identity, e.port) for p, e in sorted(node.inputs.items())}
    payload = json.dumps(
        [node.plugin, node.version, node.params.model_dump(mode="json"), upstream], sort_keys=True
    )
    return hashlib.sha256(payload.encode()).hexdigest()[:16]


def _topological(spec: Spec, nodes: dict[str, GraphNode]) -> list[str]:
    indegree = {n: len({e.node for e in g.inputs.values()}) for n, g in nodes.items()}
    ready = [n for n in (x.id for x in spec.nodes) if indegree[n] == 0]
    order: list[str] = []
    while ready:
        current = ready.pop(0)
        order.append(current)
        for downstream in dict.fromkeys(c[0] for c in nodes[current].consumers):
            indegree[downstream] -= 1
            if indegree[downstream] == 0:
                ready.append(downstream)
    if len(order) < len(nodes):
        stuck = [n.id for n in spec.nodes if n.id not in order]
        cycle = _find_cycle(nodes, stuck)
        first = cycle[0]
        raise SpecError(
            f"the graph has a cycle: {' -> '.join(cycle + [first])}",
            where=spec.where(first), node=first,
        )
    return order


def _find_cycle(nodes: dict[str, GraphNode], candidates: list[str]) -> list[str]:
    stuck = set(candidates)
    path: list[str] = []
    current = candidates[0]
    while current not in path:
        path.append(current)
        current = next(e.node for e in nodes[current].inputs.values() if e.node in stuck)
    return path[path.index(current):][::-1]


def build_graph(spec: Spec, registry: Registry) -> Graph:
    """Check ``spec`` against the registry and build its graph; raises :class:`SpecError`."""
    if not spec.nodes:
        raise SpecError("the spec has no nodes", where=str(spec.path))
    nodes: dict[str, GraphNode] = {}
    for decl in spec.nodes:
        try:
            node_type = registry.node_type(decl.plugin)
        except KeyError as exc:
            raise SpecError(str(exc.args[0]), where=spec.where(decl.id, "plugin"), node=decl.id) from None
        params = validate_params(spec, decl.id, node_type, decl.params)
        inputs = {port: _parse_edge(spec, decl.id, port, text) for port, text in decl.inputs.items()}
        nodes[decl.id] = GraphNode(
            decl.id, decl.plugin, node_type, params, inputs, registry.version_of(decl.plugin)
        )
    for node in nodes.values():
        declared = node.type.inputs
        for port, edge in node.inputs.items():
            where = spec.where(node.id, "in", port)
            if port not in declared:
                raise SpecError(
                    unknown_name_message("input port", port, dict(declared))
                    + f" of plugin '{node.plugin}'",
                    where=where, node=node.id,
                )
            if edge.node == node.id:
                raise SpecError(
                    f"the graph has a cycle: {node.id} -> {node.id}", where=where, node=node.id
                )
            if edge.node not in nodes:
                raise SpecError(
                    unknown_name_message("node", edge.node, nodes) + f" in input '{port}'",
                    where=where, node=node.id,
                )
            upstream = nodes[edge.node]
            outputs = upstream.type.outputs
            if edge.port not in outputs:
                raise SpecError(
                    unknown_name_message("output port", edge.port, dict(outputs))
                    + f" of node '{edge.node}' ({upstream.plugin}) in input '{port}'",
                    where=where, node=node.id,
                )
            have, want = outputs[edge.port].type, declared[port].type
            if not issubclass(have, want):
                raise SpecError(
                    f"input '{port}' expects {want.type_name} but '{edge.node}.{edge.port}' "
                    f"gives {have.type_name}",
                    where=where, node=node.id,
                )
            upstream.consumers.append((node.id, port, edge.port))
        for port, decl_in in declared.items():
            if decl_in.required and port not in node.inputs:
                raise SpecError(
                    f"required input '{port}' ({decl_in.type.type_name}) is not connected",
                    where=spec.where(node.id), node=node.id,
                )
    order = _topological(spec, nodes)
    for node_id in order:
        nodes[node_id].identity = _identity(nodes[node_id], nodes)
    return Graph(spec, nodes, order)
