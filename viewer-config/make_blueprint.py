#!/usr/bin/env python3
"""Writes viewer-config/tandem.rbl: the layout in which to inspect a Tandem episode.

    pip install rerun-sdk==0.36.3
    python3 viewer-config/make_blueprint.py          # regenerates tandem.rbl
    rerun episode.rrd viewer-config/tandem.rbl       # opens an episode with it

    python3 viewer-config/make_blueprint.py --still OUT.rbl
        # the same layout for still pictures (scripts/screenshots.sh): side panels folded,
        # the time panel following the end of what is loaded instead of playing from 0

The entity paths are those of `tandem::viz` (see crates/view/src/viz/mod.rs)."""

import argparse
import pathlib

import rerun.blueprint as rrb
from rerun.blueprint.datatypes import TextLogColumn, TextLogColumnKind, TimelineColumn

APPLICATION_ID = "tandem"  # tandem::viz::APPLICATION_ID: a blueprint applies to one app id

# The camera: from the worker's front corner of the table (x towards the plate, y to the
# robot's left, z up; the robot base at the origin), high enough to see into the storages,
# framing the robot, the three storages, the plate with the wall and the worker's hand at rest
# at (0.95, -0.85, 0.25) in the foreground.
EYE = [1.40, -1.24, 0.86]
LOOK_AT = [0.48, -0.32, 0.20]
# The plots' time axes: the whole episode, 0 s to its end, whatever the cursor does.
WHOLE_EPISODE = rrb.TimeAxis(
    view_range=rrb.TimeRange(start=rrb.TimeRangeBoundary.absolute(seconds=0.0), end=rrb.TimeRangeBoundary.infinite())
)


def layout(still: bool) -> rrb.Blueprint:
    cell = rrb.Spatial3DView(
        name="Cell",
        origin="cell",
        # The path the TCP left is drawn, but the last 20 s only (the recorder keeps that).
        eye_controls=rrb.EyeControls3D(
            kind=rrb.Eye3DKind.Orbital, position=EYE, look_target=LOOK_AT, eye_up=[0, 0, 1]
        ),
        line_grid=rrb.LineGrid3D(visible=False),
    )
    gantt = rrb.Spatial2DView(name="Schedule: plan (outline) against actual (filled)", origin="schedule/gantt")
    graph = rrb.GraphView(name="Task dependencies", origin="schedule/graph")
    separation = rrb.TimeSeriesView(
        name="Hand to robot (m)",
        contents=[
            "plots/separation_m",
            "plots/clearance_m",
            "plots/protective_distance_m",
            "plots/markers/evasion",
            "plots/markers/hold",
            "plots/markers/stop",
        ],
        axis_x=WHOLE_EPISODE,
        axis_y=rrb.ScalarAxis(range=(0.0, 1.2), zoom_lock=False),
        plot_legend=rrb.PlotLegend(corner=rrb.Corner2D.RightTop),
    )
    makespan = rrb.TimeSeriesView(
        name="Predicted makespan (s)",
        contents=["plots/predicted_makespan_s", "plots/markers/rejection"],
        axis_x=WHOLE_EPISODE,
        plot_legend=rrb.PlotLegend(corner=rrb.Corner2D.RightBottom),
    )
    solves = rrb.TimeSeriesView(
        name="Solve time (ms)",
        contents=["plots/solve_ms"],
        axis_x=WHOLE_EPISODE,
        plot_legend=rrb.PlotLegend(visible=False),
    )
    limits = rrb.TimeSeriesView(
        name="Speed scale and joint-limit use (0 to 1)",
        contents=["plots/speed_scale", "plots/joint_limit_use"],
        axis_x=WHOLE_EPISODE,
        axis_y=rrb.ScalarAxis(range=(0.0, 1.05)),
        plot_legend=rrb.PlotLegend(corner=rrb.Corner2D.RightBottom),
    )
    events = rrb.TextLogView(
        name="Events",
        origin="events",
        columns=rrb.TextLogColumns(
            timeline_columns=[TimelineColumn("sim_time", visible=True), TimelineColumn("step", visible=False)],
            text_log_columns=[
                TextLogColumn(TextLogColumnKind.LogLevel, visible=False),
                TextLogColumn(TextLogColumnKind.Body, visible=True),
                TextLogColumn(TextLogColumnKind.EntityPath, visible=False),
            ],
        ),
    )
    panels = [
        rrb.TimePanel(
            timeline="sim_time",
            playback_speed=1.0,
            play_state="following" if still else "playing",
            state="collapsed" if still else "expanded",
        ),
        rrb.BlueprintPanel(state="collapsed" if still else "hidden"),
        rrb.SelectionPanel(state="collapsed" if still else "hidden"),
    ]
    if still:
        panels.append(rrb.TopPanel(state="hidden"))
    return rrb.Blueprint(
        rrb.Vertical(
            rrb.Horizontal(
                cell,
                rrb.Vertical(separation, makespan, solves, limits, row_shares=[3, 2, 2, 2]),
                column_shares=[3, 2],
            ),
            rrb.Horizontal(gantt, graph, events, column_shares=[5, 2, 3]),
            row_shares=[11, 8],
        ),
        *panels,
    )


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--still", metavar="OUT", help="write the still-picture variant to OUT instead")
    args = parser.parse_args()
    if args.still:
        out = pathlib.Path(args.still)
        layout(still=True).save(APPLICATION_ID, str(out))
    else:
        out = pathlib.Path(__file__).with_name("tandem.rbl")
        layout(still=False).save(APPLICATION_ID, str(out))
    print(f"wrote {out}")
