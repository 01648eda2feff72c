"""Command line: the engine without HTTP.

    python -m app serve [--host H] [--port P]
    python -m app build [--design d.json]        # precompute and save the model (of d.json)
    python -m app regions [--kind K] [--bound B] --out regions.geojson
    python -m app check task.json                # {"points": [...]} or {"curve": {...}}
    python -m app render --out docs/regions.png     # the regions as a picture
    python -m app openapi --out openapi/openapi.json

Settings come from the same FEASIBILITY_* variables as the service.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from region_engine import load_design, load_or_build, paper_design
from region_engine.errors import QueryError

from .settings import Settings, load_settings


def _model(settings: Settings):
    mech = load_design(settings.manipulator) if settings.manipulator else paper_design()
    model, source, warnings = load_or_build(mech, settings.resolution, settings.cache_dir)
    for w in warnings:
        print(f"warning: {w}", file=sys.stderr)
    return model, source


def _write(text: str, out: str | None) -> None:
    if out:
        Path(out).write_text(text)
    else:
        sys.stdout.write(text)


def cmd_build(args: argparse.Namespace) -> None:
    settings = load_settings()
    if args.design:  # build (and cache) another design; serve it with FEASIBILITY_MANIPULATOR=<file>
        from region_engine import DesignError

        try:
            load_design(args.design)
        except DesignError as exc:
            raise SystemExit(f"invalid design file {args.design}: {exc.field}: {exc.reason}") from None
        settings = settings.model_copy(update={"manipulator": Path(args.design)})
    model, source = _model(settings)
    s = model.stats
    print(f"{source}: {len(model.aspects)} aspects, {len(model.regions)} N-regions, "
          f"{sum(len(t.label) for t in model.trees)} leaves, depth {model.depth}")  # fmt: skip
    if "build_seconds" in s:
        print(f"build {s['build_seconds']:.3f} s, {s['cells_evaluated']} cells evaluated")


def cmd_regions(args: argparse.Namespace) -> None:
    from .geojson import features

    model, _ = _model(load_settings())
    body = {"type": "FeatureCollection", "features": features(model, args.kind, args.bound)}
    _write(json.dumps(body), args.out)


def cmd_check(args: argparse.Namespace) -> None:
    from region_engine.tasks.continuous import continuous
    from region_engine.tasks.curves import make_curve
    from region_engine.tasks.point_to_point import point_to_point

    try:
        task: Any = json.loads(Path(args.task).read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise SystemExit(f"cannot read task {args.task}: {exc}") from None
    if not isinstance(task, dict) or ("points" in task) == ("curve" in task):
        raise SystemExit("a task file holds either {'points': [...]} or {'curve': {...}}")
    model, _ = _model(load_settings())
    start = (task.get("start") or {}).get("joints")
    try:
        if "points" in task:
            result = point_to_point(model, task["points"], start=start)
        else:
            result = continuous(model, make_curve(task["curve"]), samples=task.get("samples", 11), start=start)
    except QueryError as exc:
        raise SystemExit(f"invalid task: {exc.field}: {exc.reason}") from None
    _write(json.dumps(result, indent=2) + "\n", args.out)


def cmd_render(args: argparse.Namespace) -> None:
    from .render import render_png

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
    args = ap.parse_args(argv)
    args.func(args)


if __name__ == "__main__":
    main()
