//! pg_math
