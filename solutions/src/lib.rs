//! Worked solutions with the same API as `exercises/`.
