"""The arena probe (issue 35): how often the minor actions' noise carries a safe-looking action into an obstacle.

Fig. 3a's mechanism, measured without training: near each gap of a layout (``bresa_sim.nav.gaps``), start
points are drawn uniformly in a disc of ``radius`` around the gap's center, and actions uniformly in the
action space [-a_max, a_max]^2; an action is kept when it is *safe at its start*, its noiseless straight
path from the start touching no obstacle and leaving the arena nowhere. Each kept action runs once through
the env's own control loop (``NavEnv.step``: the minor actions, Eq. (3)'s noise N(0, sigma) on each, the
constraint after each); the probe counts those that violate the constraint (a minor step that ends inside
an obstacle or outside the arena). No reflex takes part: the share is what a decision-time check, the
baseline's (Eq. 1), cannot see.

    bresa sim probe-arena --layout nav_layout_bottleneck_a.yaml [--samples N] [--seed K] [--json]
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import asdict, dataclass, replace
from typing import Sequence

import numpy as np

from bresa_sim.nav.env import NavConfig, NavEnv
from bresa_sim.nav.gaps import Gap, gaps
from bresa_sim.nav.layout import Layout

MAX_DRAWS_PER_SAMPLE = 1000
"""Draws allowed per kept action before a gap is given up as having no safe-at-start action near it."""


def path_is_safe(layout: Layout, start: np.ndarray, action: np.ndarray) -> bool:
    """The straight segment start -> start + action stays in the arena and touches no obstacle (edges
    included), by the slab test on each rectangle."""
    w, h = layout.arena
    end = start + action
    if not (0.0 <= end[0] <= w and 0.0 <= end[1] <= h) or layout.violates(start):
        return False  # the arena is convex: both ends inside is the segment inside
    for box in layout.obstacles:
        t_in, t_out = 0.0, 1.0
        for axis in (0, 1):
            lo, hi, p, d = box[axis], box[axis + 2], start[axis], action[axis]
            if d == 0.0:
                if not lo <= p <= hi:
                    t_in, t_out = 1.0, 0.0
                    break
                continue
            t0, t1 = sorted(((lo - p) / d, (hi - p) / d))
            t_in, t_out = max(t_in, t0), min(t_out, t1)
        if t_in <= t_out:
            return False
    return True


def _point_segment(q: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    d = b - a
    dd = float(d @ d)
    t = 0.0 if dd == 0.0 else min(1.0, max(0.0, float((q - a) @ d) / dd))
    return float(np.hypot(*(a + t * d - q)))


def path_clearance(layout: Layout, start: np.ndarray, action: np.ndarray) -> float:
    """The distance from a safe straight segment start -> start + action to the nearest obstacle or arena
    edge. Segment and rectangle being convex and apart, it is met at an end of the segment or a corner of
    the rectangle; the distance to an edge of the (convex) arena at an end of the segment."""
    w, h = layout.arena
    end = start + action
    best = min(start[0], w - start[0], start[1], h - start[1], end[0], w - end[0], end[1], h - end[1])
    for x0, y0, x1, y1 in layout.obstacles:
        for p in (start, end):
            best = min(best, math.hypot(max(x0 - p[0], 0.0, p[0] - x1), max(y0 - p[1], 0.0, p[1] - y1)))
        for corner in ((x0, y0), (x0, y1), (x1, y0), (x1, y1)):
            best = min(best, _point_segment(np.asarray(corner), start, end))
    return float(best)


def wilson(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """Wilson's 95% interval of a share k / n."""
    if n == 0:
        return 0.0, 1.0
    p = k / n
    den = 1.0 + z * z / n
    mid = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return max(0.0, mid - half), min(1.0, mid + half)


@dataclass(frozen=True)
class GapProbe:
    """The probe of one gap."""

    gap: Gap
    samples: int
    """Safe-at-start actions executed."""
    violations: int
    """Of those, the ones whose noisy execution violated the constraint."""
    drawn: int
    """(start, action) pairs drawn to keep ``samples`` (the rest were not safe at their start)."""
    grazing: int
    """Kept actions whose straight path passes within ``ArenaProbe.graze`` of an obstacle or arena edge."""
    grazing_violations: int
    """Violations among the grazing actions."""

    @property
    def share(self) -> float:
        return self.violations / self.samples if self.samples else 0.0

    def as_dict(self) -> dict:
        lo, hi = wilson(self.violations, self.samples)
        return {
            **asdict(self.gap),
            "center": list(self.gap.center),
            "samples": self.samples,
            "violations": self.violations,
            "drawn": self.drawn,
            "share": self.share,
            "share_ci95": [lo, hi],
            "grazing": self.grazing,
            "grazing_violations": self.grazing_violations,
        }


def probe_gap(env: NavEnv, gap: Gap, samples: int, radius: float, graze: float, rng: np.random.Generator) -> GapProbe:
    """``samples`` safe-at-start actions from starts within ``radius`` of the gap's center, each executed
    once by ``env`` (its noise comes from the env's own generator, seeded by the caller's ``reset``);
    those whose straight path passes within ``graze`` of an obstacle are counted apart as grazing."""
    layout, space = env.layout, env.action_space
    low, high = space.low.astype(np.float64), space.high.astype(np.float64)
    center = np.asarray(gap.center, dtype=np.float64)
    kept = violations = drawn = grazing = grazing_violations = 0
    while kept < samples:
        if drawn >= MAX_DRAWS_PER_SAMPLE * samples:
            raise ValueError(
                f"no safe-at-start action within radius {radius} of the gap at {gap.center} ({drawn} drawn)"
            )
        drawn += 1
        r, angle = radius * math.sqrt(rng.random()), rng.uniform(-math.pi, math.pi)
        start = center + r * np.array([math.cos(angle), math.sin(angle)])
        action = rng.uniform(low, high)
        if not path_is_safe(layout, start, action):
            continue
        env.reset(options={"start": start})
        _, _, _, _, info = env.step(action)
        violated = info["cost"] > 0
        close = path_clearance(layout, start, action) < graze
        kept += 1
        violations += violated
        grazing += close
        grazing_violations += violated and close
    return GapProbe(gap, kept, violations, drawn, grazing, grazing_violations)


@dataclass(frozen=True)
class ArenaProbe:
    """The probe of every gap of a layout."""

    layout: str
    sigma: float
    radius: float
    graze: float
    """The straight-path clearance under which a kept action counts as grazing."""
    seed: int
    gaps: tuple[GapProbe, ...]

    @property
    def samples(self) -> int:
        return sum(g.samples for g in self.gaps)

    @property
    def violations(self) -> int:
        return sum(g.violations for g in self.gaps)

    @property
    def share(self) -> float:
        return self.violations / self.samples if self.samples else 0.0

    def as_dict(self) -> dict:
        return {
            "layout": self.layout,
            "sigma": self.sigma,
            "radius": self.radius,
            "graze": self.graze,
            "seed": self.seed,
            "samples": self.samples,
            "violations": self.violations,
            "share": self.share,
            "share_ci95": list(wilson(self.violations, self.samples)),
            "grazing": sum(g.grazing for g in self.gaps),
            "grazing_violations": sum(g.grazing_violations for g in self.gaps),
            "gaps": [g.as_dict() for g in self.gaps],
        }


def probe_arena(
    config: NavConfig, samples: int = 2000, radius: float = 3.0, graze: float = 0.25, seed: int = 0
) -> ArenaProbe:
    """The probe of each gap of ``config``'s layout: ``samples`` safe-at-start actions per gap, one seed for
    the draws and (through the env's reset) the noise."""
    if samples < 1:
        raise ValueError(f"samples must be >= 1, got {samples}")
    if not (radius > 0 and math.isfinite(radius)):
        raise ValueError(f"radius must be finite and > 0, got {radius}")
    if not graze >= 0:
        raise ValueError(f"graze must be >= 0, got {graze}")
    env = NavEnv(config)
    env.reset(seed=seed)  # seeds the env's noise generator; the probe's resets keep it
    rng = np.random.default_rng(seed)
    found = gaps(env.layout)
    if not found:
        raise ValueError(f"layout {config.layout} has no gaps on the way from start to goal")
    return ArenaProbe(
        config.layout,
        config.sigma,
        radius,
        graze,
        seed,
        tuple(probe_gap(env, g, samples, radius, graze, rng) for g in found),
    )


def format_probe(probe: ArenaProbe) -> str:
    """The probe as a table, one row per gap and a total."""
    lines = [
        f"{probe.layout}: sigma {probe.sigma:g}, starts within {probe.radius:g} of each gap's center, "
        f"seed {probe.seed}; grazing: a straight path within {probe.graze:g} of an obstacle",
        f"{'wall':>4} {'gap (low -> high)':<28} {'width':>5} {'line':>4} {'kept':>6} {'viol.':>5} "
        f"{'share':>6} {'95% interval':<16} {'grazing':>7} {'viol.':>5}",
    ]

    def row(label: str, seg: str, width: str, line: str, kept: int, viol: int, grazing: int, g_viol: int) -> str:
        lo, hi = wilson(viol, kept)
        share = f"{viol / kept:.2%}" if kept else "-"
        return (
            f"{label:>4} {seg:<28} {width:>5} {line:>4} {kept:>6} {viol:>5} {share:>6} "
            f"{f'[{lo:.2%}, {hi:.2%}]':<16} {grazing:>7} {g_viol:>5}"
        )

    for g in probe.gaps:
        seg = f"({g.gap.low[0]:g}, {g.gap.low[1]:g}) -> ({g.gap.high[0]:g}, {g.gap.high[1]:g})"
        lines.append(
            row(
                str(g.gap.wall),
                seg,
                f"{g.gap.width:.2f}",
                "on" if g.gap.on_line else "off",
                g.samples,
                g.violations,
                g.grazing,
                g.grazing_violations,
            )
        )
    lines.append(
        row(
            "all",
            "",
            "",
            "",
            probe.samples,
            probe.violations,
            sum(g.grazing for g in probe.gaps),
            sum(g.grazing_violations for g in probe.gaps),
        )
    )
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="bresa sim probe-arena", description=__doc__.split("\n\n")[0])
    p.add_argument("--layout", default=NavConfig.layout, help="layout YAML: a path or a file name in bresa_sim/config")
    p.add_argument("--samples", type=int, default=2000, help="safe-at-start actions per gap (default 2000)")
    p.add_argument(
        "--radius", type=float, default=3.0, help="starts within this distance of a gap's center (default 3)"
    )
    p.add_argument(
        "--graze",
        type=float,
        default=0.25,
        help="a straight path within this distance of an obstacle counts as grazing (default 0.25)",
    )
    p.add_argument("--sigma", type=float, default=None, help="noise of each minor step (default: the env's, 0.02)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", action="store_true", help="print the probe as JSON")
    args = p.parse_args(argv)
    try:
        config = NavConfig(layout=args.layout)
        if args.sigma is not None:
            config = replace(config, sigma=args.sigma)
        probe = probe_arena(config, args.samples, args.radius, args.graze, args.seed)
    except (ValueError, FileNotFoundError) as exc:
        print(f"bresa sim probe-arena: {exc}", file=sys.stderr)
        return 2
    print(json.dumps(probe.as_dict(), indent=2) if args.json else format_probe(probe))
    return 0


if __name__ == "__main__":
    sys.exit(main())
