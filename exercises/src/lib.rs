//! The learner's crate: one binary per exercise in `src/bin/`.
