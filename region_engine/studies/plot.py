"""Pictures of a study with matplotlib: a line over one varied parameter, a heat map over two
(one panel per combination of any further ones), a scatter for a sampled study.
Error rows show as grey cells marked x (or are left out of lines and scatters)."""

from __future__ import annotations

import io
import itertools
import json
from typing import Any

import numpy as np

from .run import INDEX_COLUMNS
from .spec import StudySpec, point_key

__all__ = ["plot_study"]

MAX_PANELS = 16


def _label(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:g}"
    if isinstance(v, list):
        return "[" + ", ".join(_label(x) for x in v) + "]"
    return json.dumps(v)


def _scalar(v: Any) -> float | None:
    """A position on a numeric axis: the number, or the common value of a tied list."""
    if isinstance(v, float):
        return v
    if isinstance(v, list) and v and all(isinstance(x, float) for x in v) and len(set(v)) == 1:
        return v[0]
    return None


def _value(row: dict[str, Any] | None, index: str) -> float:
    if row is None or row.get("status") != "ok" or row.get(index) is None:
        return np.nan
    return float(row[index])


def plot_study(spec: StudySpec, rows: list[dict[str, Any]], index: str = "n_connectivity") -> bytes:
    """PNG bytes of `index` over the study's varied parameters."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if index not in INDEX_COLUMNS:
        raise ValueError(f"index must be one of {', '.join(INDEX_COLUMNS)} (got {index!r})")
    by_key = {point_key(r, spec.paths): r for r in rows}
    params = list(spec.parameters)
    title = f"{index} (depth {spec.depth}, {sum(r.get('status') == 'ok' for r in rows)}/{spec.size} designs ok)"
    norm: dict[str, float] = {}  # colours span the data: connectivities of real designs bunch near 1
    if spec.samples is not None:
        fig, ax = _scatter(plt, spec, rows, index, norm)
    elif len(params) == 1:
        fig, ax = plt.subplots(figsize=(6.4, 4.0), dpi=100, layout="constrained")
        p = params[0]
        xs = [_scalar(v) for v in p.values]
        pos = xs if all(x is not None for x in xs) else list(range(len(p.values)))
        ys = [_value(by_key.get(point_key({p.path: v}, spec.paths)), index) for v in p.values]
        ax.plot(pos, ys, "o-")
        if pos != xs:
            ax.set_xticks(pos, [_label(v) for v in p.values])
        ax.set_xlabel(p.path)
        ax.set_ylabel(index)
        ax.grid(alpha=0.3)
    else:
        fig = _heat_maps(plt, spec, by_key, index, norm)
        ax = None
    if ax is None:
        fig.suptitle(title)
    else:
        ax.set_title(title)
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    plt.close(fig)
    return buf.getvalue()


def _heat_maps(plt: Any, spec: StudySpec, by_key: dict[str, Any], index: str, norm: dict[str, float]) -> Any:
    params = sorted(spec.parameters, key=lambda p: -len(p.values))
    px, py, rest = params[0], params[1], params[2:]
    panels = list(itertools.product(*(p.values for p in rest)))
    if len(panels) > MAX_PANELS:
        raise ValueError(f"{len(panels)} panels: a heat map shows two parameters and at most {MAX_PANELS} panels")
    cols = min(4, len(panels))
    nrows = -(-len(panels) // cols)
    size = (1.2 + 4.4 * cols, 0.8 + 3.8 * nrows)
    fig, axes = plt.subplots(nrows, cols, figsize=size, dpi=100, squeeze=False, layout="constrained")
    values = []
    for combo in panels:
        grid = np.full((len(py.values), len(px.values)), np.nan)
        for (i, vy), (j, vx) in itertools.product(enumerate(py.values), enumerate(px.values)):
            point = {px.path: vx, py.path: vy, **{p.path: v for p, v in zip(rest, combo, strict=True)}}
            grid[i, j] = _value(by_key.get(point_key(point, spec.paths)), index)
        values.append(grid)
    finite = np.concatenate([g[np.isfinite(g)] for g in values]) if values else np.array([])
    vmin = norm.get("vmin", float(finite.min()) if len(finite) else 0.0)
    vmax = norm.get("vmax", float(finite.max()) if len(finite) else 1.0)
    cmap = plt.get_cmap("viridis").with_extremes(bad="0.85")
    image = None
    for k, (combo, grid) in enumerate(zip(panels, values, strict=True)):
        ax = axes[k // cols][k % cols]
        image = ax.imshow(np.ma.masked_invalid(grid), origin="lower", aspect="auto", cmap=cmap, vmin=vmin, vmax=vmax)
        for i, j in itertools.product(range(grid.shape[0]), range(grid.shape[1])):
            v = grid[i, j]
            text = "x" if not np.isfinite(v) else f"{v:.3f}" if abs(v) < 10 else f"{v:.4g}"
            shade = "white" if np.isfinite(v) and v < vmin + 0.5 * (vmax - vmin) else "black"
            if grid.size <= 150:
                ax.text(j, i, text, ha="center", va="center", fontsize=7, color=shade)
        ax.set_xticks(range(len(px.values)), [_label(v) for v in px.values], rotation=45 if len(px.values) > 6 else 0)
        ax.set_yticks(range(len(py.values)), [_label(v) for v in py.values])
        ax.set_xlabel(px.path)
        ax.set_ylabel(py.path)
        if rest:
            ax.set_title(", ".join(f"{p.path} = {_label(v)}" for p, v in zip(rest, combo, strict=True)), fontsize=9)
    for k in range(len(panels), nrows * cols):
        axes[k // cols][k % cols].axis("off")
    fig.colorbar(image, ax=axes, label=index, shrink=0.9)
    return fig


def _scatter(plt: Any, spec: StudySpec, rows: list[dict[str, Any]], index: str, norm: dict[str, float]) -> Any:
    ok = [r for r in rows if r.get("status") == "ok" and r.get(index) is not None]
    coords = [[_scalar(r[p]) for p in spec.paths[:2]] for r in ok]
    if any(c is None for row in coords for c in row):
        raise ValueError("a sampled study is drawn over numbers or tied lists only")
    fig, ax = plt.subplots(figsize=(6.4, 4.8), dpi=100, layout="constrained")
    xy = np.asarray(coords, float).reshape(-1, len(spec.paths[:2]))
    vals = np.asarray([r[index] for r in ok], float)
    if xy.shape[1] == 1:
        ax.plot(xy[:, 0], vals, "o")
        ax.set_ylabel(index)
    else:
        sc = ax.scatter(xy[:, 0], xy[:, 1], c=vals, cmap="viridis", **norm)
        fig.colorbar(sc, ax=ax, label=index)
        ax.set_ylabel(spec.paths[1])
    ax.set_xlabel(spec.paths[0])
    return fig, ax
