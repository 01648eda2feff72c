"""Command line: the engine without HTTP.

    python -m app serve [--host H] [--port P]
    python -m app build [--design d.json]        # precompute and save the model (of d.json)
    python -m app regions [--kind K] [--bound B] --out regions.geojson
    python -m app check task.json                # {"points": [...]} or {"curve": {...}}
    python -m app plan task.json [--design d.json] --out plan.csv   # the task's motion plan
    python -m app render --out docs/regions.png     # the regions as a picture
    python -m app openapi --out openapi/openapi.json
    python -m app study spec.json --out results.parquet [--workers N | --scheduler tcp://h:8786] [--resume]

Settings come from the same FEASIBILITY_* variables as the service.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from region_engine import QueryError, load_design

from .cli_io import load_model as _model
from .cli_io import read_task
from .cli_io import write as _write
from .progress_bar import BuildProgress
from .settings import Settings, load_settings


def cmd_build(args: argparse.Namespace) -> None:
    settings = load_settings()
    if args.design:  # build (and cache) another design; serve it with FEASIBILITY_MANIPULATOR=<file>
        from region_engine import DesignError

        try:
            load_design(args.design)
        except DesignError as exc:
            raise SystemExit(f"invalid design file {args.design}: {exc}") from None
        settings = settings.model_copy(update={"manipulator": Path(args.design)})
    # the build's progress on stderr: a live bar on a terminal, a line per 10% elsewhere
    model, source = _model(settings, progress=BuildProgress())
    s = model.stats
    print(f"{source}: {len(model.aspects)} aspects, {len(model.regions)} N-regions, "
          f"{sum(len(t.label) for t in model.trees)} leaves, depth {model.depth}")  # fmt: skip
    if "build_seconds" in s:
        print(f"build {s['build_seconds']:.3f} s, {s['cells_evaluated']} cells evaluated")
    from region_engine import warm

    warm(model)  # compiles the small-task kernels into numba's disk cache too (a baked image starts warm)


def cmd_regions(args: argparse.Namespace) -> None:
    from .formats.geojson import features

    model, _ = _model(load_settings())
    body = {"type": "FeatureCollection", "features": features(model, args.kind, args.bound)}
    _write(json.dumps(body), args.out)


def cmd_export(args: argparse.Namespace) -> None:
    from .formats.vtu import region_mesh, write_vtu

    model, _ = _model(load_settings())
    try:
        mesh = region_mesh(model, args.region)
    except KeyError:
        raise SystemExit(f"no region {args.region!r} (ids: W, N1.., T1..)") from None
    write_vtu(mesh, args.out)
    print(f"{args.out}: {len(mesh.cells[0].data)} cells of {args.region}", file=sys.stderr)


def cmd_check(args: argparse.Namespace) -> None:
    from region_engine import continuous, make_curve, point_to_point, pose_axes

    task = read_task(args.task)
    model, _ = _model(load_settings())
    start = (task.get("start") or {}).get("joints")
    try:
        if "points" in task:
            result = point_to_point(model, task["points"], start=start)
        else:
            curve = make_curve(task["curve"], dim=model.mechanism.dim, axes=pose_axes(model.mechanism))
            result = continuous(model, curve, samples=task.get("samples", 11), start=start)
    except QueryError as exc:
        raise SystemExit(f"invalid task: {exc.field}: {exc.reason}") from None
    _write(json.dumps(result, indent=2) + "\n", args.out)


def cmd_render(args: argparse.Namespace) -> None:
    from .formats.render import render_png

    model, _ = _model(load_settings())
    Path(args.out).write_bytes(render_png(model))


def cmd_openapi(args: argparse.Namespace) -> None:
    from .main import create_app

    _write(json.dumps(openapi_document(create_app(Settings())), indent=2) + "\n", args.out)


def openapi_document(app: Any) -> dict[str, Any]:
    """The schema of the FastAPI app inside the body guard."""
    return app.app.openapi()


def cmd_serve(args: argparse.Namespace) -> None:
    import uvicorn

    load_settings()
    uvicorn.run("app.main:app", host=args.host, port=args.port)


def cmd_study(args: argparse.Namespace) -> None:
    """Run a design study: one row per design, written as it completes."""
    import time

    from region_engine.studies import (
        Progress,
        RowWriter,
        SpecError,
        StudyIncomplete,
        StudySpec,
        plot_study,
        point_key,
        run_study,
        study_client,
    )

    t0 = time.perf_counter()
    if args.workers is not None and args.workers < 0:
        raise SystemExit("invalid option: --workers must be >= 0")
    try:
        spec = StudySpec.load(args.spec)
        fmt = args.format or ("csv" if args.out.lower().endswith(".csv") else "parquet")
        writer = RowWriter(args.out, spec, fmt, resume=args.resume)
    except SpecError as exc:
        raise SystemExit(f"invalid study: {exc.field}: {exc.reason}") from None
    done = sum(point_key(p, spec.paths) in writer.done for p in spec.points())
    if done:
        print(f"resuming: {done} of {spec.size} designs already in {args.out}", file=sys.stderr)
    bar: list[Progress] = []

    def run(client: Any) -> None:
        bar.append(Progress(spec.size, done=done))

        def on_row(row: dict[str, Any]) -> None:
            writer.add(row)
            bar[0].step(error=row["status"] == "error")

        run_study(spec, client, skip=writer.done, on_row=on_row, area=args.area, cache_dir=args.cache)

    def stop() -> None:
        if bar:
            bar[0].close()
        writer.close(complete=False)

    try:
        if args.workers == 0 and not args.scheduler:
            run(None)
        else:
            with study_client(args.scheduler, args.workers) as client:
                workers = len(client.scheduler_info()["workers"])
                print(f"dask: {workers} workers, scheduler {client.scheduler.address}", file=sys.stderr)
                run(client)
    except StudyIncomplete as exc:
        stop()
        raise SystemExit(f"{exc}\nrun again with --resume to retry them") from None
    except OSError as exc:  # includes timeouts: no scheduler at that address
        stop()
        raise SystemExit(f"cannot reach the Dask scheduler {args.scheduler}: {exc}") from None
    except BaseException:
        stop()
        raise
    bar[0].close()
    writer.close()
    rows = list(writer.rows.values())
    errors = sum(r["status"] == "error" for r in rows)
    print(f"{len(rows)} rows ({errors} error rows) in {args.out}, {time.perf_counter() - t0:.1f} s", file=sys.stderr)
    if args.plot:
        try:
            Path(args.plot).write_bytes(plot_study(spec, rows, args.index))
        except ValueError as exc:
            raise SystemExit(f"cannot plot: {exc} (the rows are in {args.out})") from None


def _study_parser(sub: Any) -> None:
    p = sub.add_parser("study", help="run a design study (many designs, one row each) on Dask")
    p.add_argument("spec", help="study JSON: base design, vary (path -> values or range), depth, samples")
    p.add_argument("--out", required=True, help="results file (.parquet, or .csv)")
    p.add_argument("--format", choices=["parquet", "csv"], help="default: by the suffix of --out")
    p.add_argument("--workers", type=int, help="LocalCluster worker processes (default: one per core; 0: serial)")
    p.add_argument("--scheduler", help="address of a running Dask scheduler, e.g. tcp://host:8786")
    p.add_argument("--resume", action="store_true", help="skip designs already in --out")
    p.add_argument("--area", choices=["estimate", "inner"], help="area measure of the indices (see README)")
    p.add_argument("--cache", help="model cache directory the workers load from and save to (default: none)")
    p.add_argument("--plot", help="write a PNG of --index over the varied parameters")
    p.add_argument("--index", default="n_connectivity", help="index to plot (default n_connectivity)",
                   choices=["aspects", "n_regions", "workspace_area", "n_connectivity", "t_connectivity"])  # fmt: skip
    p.set_defaults(func=cmd_study)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(
        prog="python -m app", description=__doc__, formatter_class=argparse.RawTextHelpFormatter
    )
    sub = ap.add_subparsers(dest="command", required=True)
    p = sub.add_parser("serve", help="run the HTTP service")
    p.add_argument("--host", default="127.0.0.1")
    p.add_argument("--port", type=int, default=8000)
    p.set_defaults(func=cmd_serve)
    p = sub.add_parser("build", help="precompute and save the region model")
    p.add_argument("--design", help="design JSON file (default: FEASIBILITY_MANIPULATOR or the paper's)")
    p.set_defaults(func=cmd_build)
    p = sub.add_parser("regions", help="write region geometry as GeoJSON")
    p.add_argument("--kind", choices=["workspace", "n-connected", "t-connected"])
    p.add_argument("--bound", choices=["inner", "estimate", "outer"], default="estimate")
    p.add_argument("--out")
    p.set_defaults(func=cmd_regions)
    p = sub.add_parser("export", help="write a region's inner cells as a VTK .vtu file (ParaView)")
    p.add_argument("--region", required=True, help="region id: W, N1.., T1..")
    p.add_argument("--out", required=True, help="the .vtu file")
    p.set_defaults(func=cmd_export)
    p = sub.add_parser("check", help="answer a point-to-point or continuous task from a JSON file")
    p.add_argument("task")
    p.add_argument("--out")
    p.set_defaults(func=cmd_check)
    p = sub.add_parser("render", help="draw the regions as a PNG (the paper's figures)")
    p.add_argument("--out", required=True)
    p.set_defaults(func=cmd_render)
    p = sub.add_parser("openapi", help="print the OpenAPI document")
    p.add_argument("--out")
    p.set_defaults(func=cmd_openapi)
    _study_parser(sub)
    from .plan_cli import add_parser

    add_parser(sub)
    args = ap.parse_args(argv)
    args.func(args)


if __name__ == "__main__":
    main()
