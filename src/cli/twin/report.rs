//! What `tandem run` prints at the end of an episode, and its exit code.

use crate::twin::TwinReport;

use crate::cli::CliError;

/// Prints the report and turns an unfinished episode into a non-zero exit.
pub(super) fn finish(
    name: &str,
    report: &TwinReport,
    json: bool,
    kind: &str,
) -> Result<(), CliError> {
    for note in &report.hand_notes {
        eprintln!("hand: {note}");
    }
    if json {
        let value = serde_json::to_value(report).map_err(|e| CliError::bad_input(e.to_string()))?;
        println!("{value}");
    } else {
        print!("{}", describe(name, report, kind));
    }
    if report.timed_out || report.tasks_done < report.tasks_total || report.stopped.is_some() {
        let why = match (&report.stopped, report.timed_out) {
            (Some(why), _) => format!(" ({why})"),
            (None, true) => " (time limit)".to_string(),
            (None, false) => String::new(),
        };
        return Err(CliError {
            code: 1,
            message: format!(
                "the episode ended with {} of {} tasks done{why}",
                report.tasks_done, report.tasks_total
            ),
        });
    }
    Ok(())
}

fn describe(name: &str, r: &TwinReport, kind: &str) -> String {
    let mut out = String::new();
    for line in &r.log {
        out.push_str(line);
        out.push('\n');
    }
    let opt = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.1} s"));
    out.push_str(&format!(
        "\n{name}: {kind}\n\
         makespan            {} (first plan {})\n\
         tasks done          {} of {}\n\
         blocks at goal      {} (off the table: {}); worst error {:.1} mm, {:.2} deg\n\
         grasp retries       {} (place retries {})\n\
         joint-limit use     {:.3} (position {:.3}, velocity {:.3}, torque {:.3})\n\
         re-plans            {}, rejections {}, undos {}, failed tasks {}\n\
         real-time factor    {:.1}x ({:.1} s simulated in {:.2} s)\n{}",
        opt(r.makespan_s),
        opt(r.planned_makespan_s),
        r.tasks_done,
        r.tasks_total,
        r.blocks_at_goal,
        r.blocks_off_table,
        r.worst_goal_distance_m * 1000.0,
        r.worst_goal_angle_deg,
        r.grasp_retries,
        r.place_retries,
        r.max_joint_limit_use,
        r.joint_position_use,
        r.joint_velocity_use,
        r.joint_torque_use,
        r.replans,
        r.rejections,
        r.undos,
        r.failures,
        r.real_time_factor,
        r.sim_time_s,
        r.wall_s,
        match r.min_separation_m {
            Some(d) => format!(
                "hand                min separation {:.3} m; evaded {} times ({:.1} s); unknown {} ticks\n",
                d,
                r.evasions.len(),
                r.evasions.iter().map(|(a, b, _)| b - a).sum::<f64>(),
                r.hand_unknown_ticks
            ),
            None => String::new(),
        },
    ));
    if !r.tasks_by_agent.is_empty() {
        let by: Vec<String> = r
            .tasks_by_agent
            .iter()
            .map(|(a, n)| format!("{a} {n}"))
            .collect();
        out.push_str(&format!("tasks by agent      {}\n", by.join(", ")));
    }
    if !r.faults.is_empty() {
        out.push_str(&format!("faults              {}\n", r.faults.join("; ")));
    }
    if let Some(lag) = r.monitor_lag_rad {
        out.push_str(&format!(
            "monitor             the twin mirrored the arm within {lag:.4} rad\n"
        ));
    }
    if let Some(why) = &r.stopped {
        out.push_str(&format!("stopped             {why}\n"));
    }
    out
}
