#!/usr/bin/env python3
"""Learning curves of several training runs as one SVG figure (no plotting dependency).

    scripts/learning_curves.py OUT.svg LABEL=RUN_DIR [LABEL=RUN_DIR ...]

Each run directory's eval.csv (the trainer's deterministic evaluations: steps and
mean_throughput_veh_per_h, else mean_return) is one line; runs with the same LABEL share a
colour (e.g. three training seeds of one configuration).
"""
import csv
import os
import sys

COLOURS = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#17becf"]


def read_curve(run_dir):
    path = os.path.join(run_dir, "eval.csv")
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows:
        raise SystemExit(f"{path}: no rows")
    key = "mean_throughput_veh_per_h" if "mean_throughput_veh_per_h" in rows[0] else "mean_return"
    return [float(r["steps"]) for r in rows], [float(r[key]) for r in rows], key


def main(argv):
    if len(argv) < 3:
        raise SystemExit(__doc__)
    out = argv[1]
    runs = []
    for a in argv[2:]:
        if "=" not in a:
            raise SystemExit(f"{a}: expected LABEL=RUN_DIR")
        label, run = a.rsplit("=", 1)
        x, y, key = read_curve(run)
        runs.append((label, run, x, y, key))
    labels = []
    for r in runs:
        if r[0] not in labels:
            labels.append(r[0])
    xs = [v for r in runs for v in r[2]]
    ys = [v for r in runs for v in r[3]]
    x0, x1 = 0.0, max(xs)
    y0, y1 = min(ys), max(ys)
    pad = 0.05 * (y1 - y0 if y1 > y0 else 1.0)
    y0, y1 = y0 - pad, y1 + pad
    w, h, ml, mr, mt, mb = 900, 520, 80, 220, 40, 60
    pw, ph = w - ml - mr, h - mt - mb

    def px(x):
        return ml + pw * (x - x0) / (x1 - x0)

    def py(y):
        return mt + ph * (1.0 - (y - y0) / (y1 - y0))

    s = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" '
         f'font-family="sans-serif" font-size="12">',
         f'<rect width="{w}" height="{h}" fill="white"/>',
         f'<rect x="{ml}" y="{mt}" width="{pw}" height="{ph}" fill="none" stroke="black"/>']
    for k in range(6):
        yv = y0 + (y1 - y0) * k / 5
        s.append(f'<line x1="{ml}" y1="{py(yv):.1f}" x2="{ml + pw}" y2="{py(yv):.1f}" '
                 f'stroke="#ddd"/>')
        s.append(f'<text x="{ml - 6}" y="{py(yv) + 4:.1f}" text-anchor="end">{yv:.0f}</text>')
        xv = x0 + (x1 - x0) * k / 5
        s.append(f'<text x="{px(xv):.1f}" y="{mt + ph + 18}" text-anchor="middle">'
                 f'{xv / 1000:.0f}k</text>')
    key = runs[0][4]
    s.append(f'<text x="{ml + pw / 2}" y="{h - 15}" text-anchor="middle">environment steps</text>')
    s.append(f'<text x="18" y="{mt + ph / 2}" text-anchor="middle" '
             f'transform="rotate(-90 18 {mt + ph / 2})">{key} (deterministic evaluation)</text>')
    s.append(f'<text x="{ml}" y="24">learning curves (trainer evaluation envs, '
             f'seeds train.seed + 1000003 + i)</text>')
    for label, run, x, y, _ in runs:
        c = COLOURS[labels.index(label) % len(COLOURS)]
        pts = " ".join(f"{px(a):.1f},{py(b):.1f}" for a, b in zip(x, y))
        s.append(f'<polyline points="{pts}" fill="none" stroke="{c}" stroke-width="1.5" '
                 f'opacity="0.8"><title>{run}</title></polyline>')
    for i, label in enumerate(labels):
        c = COLOURS[i % len(COLOURS)]
        yy = mt + 20 + 20 * i
        s.append(f'<line x1="{ml + pw + 15}" y1="{yy}" x2="{ml + pw + 40}" y2="{yy}" '
                 f'stroke="{c}" stroke-width="3"/>')
        s.append(f'<text x="{ml + pw + 45}" y="{yy + 4}">{label}</text>')
    s.append("</svg>")
    tmp = out + ".tmp"
    with open(tmp, "w") as f:
        f.write("\n".join(s) + "\n")
    os.replace(tmp, out)


if __name__ == "__main__":
    main(sys.argv)
