//! The paper's benchmark cases (`shared/reference/cobos-study.md`).
