#!/usr/bin/env python3
"""Writes viewer-config/tandem.rbl: the layout in which to inspect a Tandem episode.

    pip install rerun-sdk==0.36.3
    python3 viewer-config/make_blueprint.py          # regenerates tandem.rbl
    rerun episode.rrd viewer-config/tandem.rbl       # opens an episode with it

The entity paths are those of `tandem::viz` (see crates/view/src/viz/mod.rs)."""

import pathlib

import rerun.blueprint as rrb

APPLICATION_ID = "tandem"  # tandem::viz::APPLICATION_ID: a blueprint applies to one app id

blueprint = rrb.Blueprint(
    rrb.Horizontal(
        rrb.Spatial3DView(name="Cell", origin="cell"),
        rrb.Vertical(
            rrb.Spatial2DView(name="Schedule: plan against actual", origin="schedule/gantt"),
            rrb.GraphView(name="Dependencies", origin="schedule/graph"),
            row_shares=[3, 2],
        ),
        rrb.Vertical(
            rrb.TimeSeriesView(name="Makespan and solves", contents=["plots/predicted_makespan_s", "plots/solve_ms"]),
            rrb.TimeSeriesView(
                name="Safety and limits",
                contents=["plots/separation_m", "plots/joint_limit_use", "plots/evading"],
            ),
            rrb.TextLogView(name="Events", origin="events"),
        ),
        column_shares=[5, 4, 3],
    ),
    collapse_panels=False,
)

if __name__ == "__main__":
    out = pathlib.Path(__file__).with_name("tandem.rbl")
    blueprint.save(APPLICATION_ID, str(out))
    print(f"wrote {out}")
