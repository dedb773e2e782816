"""The ``workbench`` command line. Exit codes: 0 ok, 1 runtime failure, 2 bad usage or input."""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import sys
import traceback
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

from workbench.errors import WorkbenchError
from workbench.executor import RunResult
from workbench.plugins import Registry, default_registry


def _print_summary(result: RunResult, out: Any = sys.stdout) -> None:
    rows = [("node", "plugin", "frames", "ms/frame", "fps", "served")]
    for stats in result.stats.values():
        ms = 1000 * stats.seconds / stats.frames if stats.frames else 0.0
        rate = f"{stats.fps:.1f}" if stats.frames and stats.seconds > 0 else "-"
        served = stats.served_from + (f" (shared by {stats.shared_by})" if stats.shared_by > 1 else "")
        rows.append((stats.node, stats.plugin, str(stats.frames), f"{ms:.2f}", rate, served))
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    for index, row in enumerate(rows):
        print("  ".join(cell.ljust(w) for cell, w in zip(row, widths, strict=True)), file=out)
        if index == 0:
            print("  ".join("-" * w for w in widths), file=out)
    status = "interrupted" if result.interrupted else "done"
    fps = result.frames / result.seconds if result.seconds > 0 else 0.0
    where = f", recorded to {result.recording}" if result.recording else ""
    print(f"{result.spec_name}: {status}, {result.frames} frames in {result.seconds:.2f} s ({fps:.1f} fps){where}", file=out)


@contextlib.contextmanager
def _redirected(fd: int, target: str | int) -> Iterator[None]:
    """Point file descriptor ``fd`` at ``target`` (a path, or another descriptor) for the block."""
    sys.stdout.flush()
    sys.stderr.flush()
    try:
        saved = os.dup(fd)
    except OSError:  # no such descriptor (embedded use): nothing to redirect
        yield
        return
    opened = os.open(target, os.O_WRONLY) if isinstance(target, str) else os.dup(target)
    os.dup2(opened, fd)
    os.close(opened)
    try:
        yield
    finally:
        sys.stdout.flush()
        sys.stderr.flush()
        os.dup2(saved, fd)
        os.close(saved)


def native_banners_discarded() -> contextlib.AbstractContextManager[None]:
    """Discard what compiled libraries print on stderr while plugins are imported.

    Some print a build banner at import; a user's terminal should show only our one-sentence
    errors. A plugin that fails to import is still reported: its exception is kept, not printed.
    """
    return _redirected(2, os.devnull)


def native_stdout_to_stderr() -> contextlib.AbstractContextManager[None]:
    """Send what compiled libraries print on stdout to stderr while nodes run.

    Some print on connect (pybullet's ``argv[0]=``); stdout then carries only the command's own
    output, so ``--json`` stays parseable.
    """
    return _redirected(1, 2)


def _progress(total: int | None, label: str) -> Any:
    if not sys.stderr.isatty():
        return None
    from tqdm import tqdm

    return tqdm(total=total, unit="frame", desc=label, file=sys.stderr, leave=False)


def _warn(text: str) -> None:
    print(f"warning: {text}", file=sys.stderr)


def cmd_run(args: argparse.Namespace, registry: Registry) -> int:
    from workbench.executor import Executor
    from workbench.pipeline import load_graph, package_versions

    graph, bound = load_graph(args.spec, inputs=args.input, overrides=args.set, registry=registry)
    record = Path(args.record) if args.record else (Path(graph.spec.record.path) if graph.spec.record.path else None)
    if record is not None:
        record.parent.mkdir(parents=True, exist_ok=True)
    executor = Executor(
        [graph], bound, records=[record], versions=package_versions(registry),
        replay=Path(args.replay) if args.replay else None,
        cache_dir=Path(args.cache) if args.cache else None,
        max_frames=args.frames, on_warning=_warn,
    )
    bar: Any = None
    reached = [0]

    def on_frame(count: int) -> None:
        nonlocal bar
        reached[0] = count
        if bar is None:
            bar = _progress(executor.length(), graph.spec.name) or False
        if bar:
            bar.update(1)
        elif args.progress_every and count % args.progress_every == 0:
            print(f"frame {count}", file=sys.stderr, flush=True)

    executor.on_frame = on_frame
    try:
        with native_stdout_to_stderr():
            result = executor.run()[0]
    finally:
        if bar:
            bar.close()
    _print_summary(result)
    return 130 if result.interrupted else 0


def cmd_validate(args: argparse.Namespace, registry: Registry) -> int:
    from workbench.ab import check_specs

    for path in args.spec:
        for graph in check_specs(path, registry):
            print(f"{path}: {graph.spec.name}: ok ({len(graph.nodes)} nodes)")
    return 0


def _node_description(registry: Registry, name: str) -> dict[str, Any]:
    node_type = registry.node_types[name]
    info = registry.node_plugin.get(name)
    params = {}
    for key, fld in node_type.Params.model_fields.items():
        default = fld.get_default(call_default_factory=True)
        params[key] = {
            "type": getattr(fld.annotation, "__name__", str(fld.annotation)),
            "default": default if isinstance(default, (int, float, str, bool, list, dict, type(None))) else repr(default),
            "doc": fld.description or "",
        }
    return {
        "name": name,
        "kind": node_type.kind.value,
        "plugin": info.name if info else "?",
        "package": info.distribution if info else "?",
        "version": info.version if info else "?",
        "doc": (node_type.doc or (node_type.__doc__ or "")).strip().split("\n")[0],
        "inputs": {p: {"type": i.type.type_name, "required": i.required} for p, i in node_type.inputs.items()},
        "outputs": {p: o.type.type_name for p, o in node_type.outputs.items()},
        "params": params,
    }


def cmd_plugins(args: argparse.Namespace, registry: Registry) -> int:
    described = [_node_description(registry, n) for n in sorted(registry.node_types)]
    broken = [{"plugin": p.name, "module": p.module, "error": p.error} for p in registry.plugins if p.error]
    if args.json:
        print(json.dumps({"node_types": described, "broken": broken,
                          "plugins": [{"name": p.name, "package": p.distribution, "version": p.version,
                                       "node_types": list(p.node_types), "commands": list(p.commands),
                                       "metrics": list(p.metrics)} for p in registry.plugins if not p.error]},
                         indent=2))
        return 0
    for node in described:
        print(f"{node['name']}  [{node['kind']}]  {node['package']} {node['version']} ({node['plugin']})")
        if node["doc"]:
            print(f"    {node['doc']}")
        for port, spec in node["inputs"].items():
            optional = "" if spec["required"] else ", optional"
            print(f"    in   {port}: {spec['type']}{optional}")
        for port, type_name in node["outputs"].items():
            print(f"    out  {port}: {type_name}")
        for key, param in node["params"].items():
            print(f"    param {key}: {param['type']} = {param['default']!r}")
    for item in broken:
        print(f"broken plugin '{item['plugin']}' ({item['module']}): {item['error']}")
    return 0


def write_schemas(registry: Registry, out: Path) -> list[Path]:
    """Write the pipeline spec's and every message type's JSON Schema under ``out``."""
    from workbench.spec import PipelineFile

    out.mkdir(parents=True, exist_ok=True)
    (out / "messages").mkdir(exist_ok=True)
    written = []
    spec_path = out / "pipeline.schema.json"
    spec_path.write_text(json.dumps(PipelineFile.model_json_schema(by_alias=True), indent=2, sort_keys=True) + "\n")
    written.append(spec_path)
    for name in sorted(registry.message_types):
        path = out / "messages" / f"{name}.json"
        path.write_text(json.dumps(registry.message_types[name].json_schema(), indent=2, sort_keys=True) + "\n")
        written.append(path)
    return written


def cmd_schema(args: argparse.Namespace, registry: Registry) -> int:
    written = write_schemas(registry, Path(args.out))
    print(f"wrote {len(written)} schemas to {args.out}")
    return 0


def cmd_inspect(args: argparse.Namespace, registry: Registry) -> int:
    from workbench.recording import describe

    info = describe(Path(args.recording))
    if args.json:
        print(json.dumps(info, indent=2, default=str))
        return 0
    complete = "complete" if info["complete"] else f"INCOMPLETE (writer stopped; {info['recovered_messages']} messages recovered by scanning)"
    meta = info.get("metadata", {}).get("workbench", {})
    rows = [
        ("file", f"{info['path']} ({info['size_bytes'] / 1e6:.2f} MB, {complete})"),
        ("library", info.get("library", "")),
        ("duration", f"{info['duration_s']:.3f} s"),
        ("messages", str(info["message_count"])),
    ]
    if meta:
        rows.append(("spec", f"{meta.get('spec_name', '?')} ({meta.get('spec_path', '?')})"))
        rows += [(k, v) for k, v in sorted(meta.items()) if k.startswith("input.")]
    for key, value in rows:
        print(f"{key + ':':<13}{value}")
    channels = info.get("channels", [])
    width = max((len(c["topic"]) for c in channels), default=10)
    print(f"channels:    {len(channels)}")
    for channel in channels:
        hz = f"{channel['frequency_hz']:.1f} Hz" if channel.get("frequency_hz") else "-"
        print(f"  {channel['topic']:<{width}}  {channel['message_count']:>7} msgs  {hz:>9}  {channel['schema']}")
    for attachment in info.get("attachments", []):
        print(f"attachment:  {attachment['name']} ({attachment['media_type']}, {attachment['size_bytes']} bytes)")
    return 0


def cmd_compare(args: argparse.Namespace, registry: Registry) -> int:
    from workbench.compare import run_compare_cli

    return run_compare_cli(
        [Path(p) for p in args.runs], Path(args.truth) if args.truth else None, args.json,
        Path(args.report) if args.report else None,
    )


def cmd_ab(args: argparse.Namespace, registry: Registry) -> int:
    from workbench.ab import run_variants

    out_dir = Path(args.out or (Path(args.report) / "runs" if args.report else "ab-runs"))
    with native_stdout_to_stderr():
        variants, results = run_variants(
            args.specs, inputs=args.input, out_dir=out_dir, overrides=args.set,
            max_frames=args.frames, registry=registry, on_warning=_warn,
        )
    for result in results:
        _print_summary(result, out=sys.stderr if args.json else sys.stdout)
    if any(r.interrupted for r in results):
        return 130
    from workbench.compare import run_compare_cli

    return run_compare_cli(
        [v.record for v in variants], Path(args.truth) if args.truth else None, args.json,
        Path(args.report) if args.report else None,
    )


def cmd_batch(args: argparse.Namespace, registry: Registry) -> int:
    import glob

    from workbench.batch import run_batch
    from workbench.errors import InputError

    inputs = sorted({p for pattern in args.inputs for p in glob.glob(pattern, recursive=True)})
    if not inputs:
        raise InputError(f"--inputs {' '.join(args.inputs)} matches no file or folder")
    summary = run_batch(
        Path(args.spec), inputs, Path(args.out),
        executor="dask" if args.scheduler else args.executor, scheduler=args.scheduler,
        workers=args.workers, overrides=args.set, max_frames=args.frames, retries=args.retries,
    )
    print(summary.table())
    return 130 if summary.interrupted else summary.exit_code


def build_parser(registry: Registry) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="workbench", description="Motion Workbench: typed pipelines for motion from video.")
    parser.add_argument("--debug", action="store_true", help="show tracebacks")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    run = sub.add_parser("run", help="run a pipeline")
    run.add_argument("spec")
    run.add_argument("--input", action="append", default=[], metavar="[NAME=]PATH", help="a video, image folder or dataset folder")
    run.add_argument("--record", metavar="OUT.mcap")
    run.add_argument("--set", action="append", default=[], metavar="NODE.PARAM=VALUE")
    run.add_argument("--frames", type=int, metavar="N")
    run.add_argument("--replay", metavar="RUN.mcap", help="take recorded outputs of matching upstream nodes instead of recomputing")
    run.add_argument("--cache", metavar="DIR", help="on-disk cache of node outputs keyed by identity and input hash")
    run.add_argument("--progress-every", type=int, default=0, metavar="N", help="print 'frame N' every N frames when not on a TTY")
    run.set_defaults(handler=cmd_run)

    validate = sub.add_parser("validate", help="load and type-check specs")
    validate.add_argument("spec", nargs="+")
    validate.set_defaults(handler=cmd_validate)

    plugins = sub.add_parser("plugins", help="list node types, ports and params")
    plugins.add_argument("--json", action="store_true")
    plugins.set_defaults(handler=cmd_plugins)

    schema = sub.add_parser("schema", help="write JSON Schemas of the spec and message types")
    schema.add_argument("--out", default="schemas")
    schema.set_defaults(handler=cmd_schema)

    inspect = sub.add_parser("inspect", help="channels, counts, schemas and embedded spec of a recording")
    inspect.add_argument("recording")
    inspect.add_argument("--json", action="store_true")
    inspect.set_defaults(handler=cmd_inspect)

    compare = sub.add_parser("compare", help="metrics of runs side by side, against a truth")
    compare.add_argument("runs", nargs="+", metavar="RUN.mcap")
    compare.add_argument("--truth", metavar="TRUTH.mcap")
    compare.add_argument("--json", action="store_true")
    compare.add_argument("--report", metavar="DIR", help="write DIR/index.html with plots")
    compare.set_defaults(handler=cmd_compare)

    ab = sub.add_parser("ab", help="run specs (or an A/B file's variants, or a sweep) together, then compare")
    ab.add_argument("specs", nargs="+", metavar="SPEC")
    ab.add_argument("--input", action="append", default=[], metavar="[NAME=]PATH")
    ab.add_argument("--truth", metavar="TRUTH.mcap")
    ab.add_argument("--report", metavar="DIR")
    ab.add_argument("--out", metavar="DIR", help="where the variants' recordings go (default: REPORT/runs)")
    ab.add_argument("--set", action="append", default=[], metavar="NODE.PARAM=VALUE")
    ab.add_argument("--frames", type=int, metavar="N")
    ab.add_argument("--json", action="store_true")
    ab.set_defaults(handler=cmd_ab)

    batch = sub.add_parser("batch", help="run a spec over many clips; Dask for more than one machine")
    batch.add_argument("spec")
    batch.add_argument("--inputs", action="append", required=True, metavar="GLOB", help="quote it: 'clips/*'")
    batch.add_argument("--executor", choices=["local", "process", "dask"], default="local")
    batch.add_argument("--scheduler", metavar="ADDR", help="tcp://host:port of a Dask scheduler (implies --executor dask)")
    batch.add_argument("--workers", type=int)
    batch.add_argument("--retries", type=int, default=2)
    batch.add_argument("--set", action="append", default=[], metavar="NODE.PARAM=VALUE")
    batch.add_argument("--frames", type=int, metavar="N")
    batch.add_argument("--out", required=True, metavar="DIR")
    batch.set_defaults(handler=cmd_batch)

    for name, command in sorted(registry.commands.items()):
        plugin_parser = sub.add_parser(name, help=command.help)
        command.add_arguments(plugin_parser)
        plugin_parser.set_defaults(handler=lambda a, r, c=command: c.run(a))
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in argv
    try:
        with native_banners_discarded():
            registry = default_registry()
        parser = build_parser(registry)
        args = parser.parse_args(argv)
        code: int = args.handler(args, registry)
        return code
    except WorkbenchError as exc:
        if debug:
            traceback.print_exc()
        print(f"error: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return 0
    except Exception as exc:
        if debug:
            traceback.print_exc()
        print(f"error: unexpected {type(exc).__name__}: {exc} (rerun with --debug for the traceback)", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
