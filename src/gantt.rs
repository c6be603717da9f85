//! Terminal Gantt charts.
