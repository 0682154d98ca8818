//! Epoch rows and the learning curve read from them, as runs and exercise checks both log
//! them: one row per epoch of `(column, value)` pairs in `progress.txt` order, and Spinning
//! Up's Performance against `TotalEnvInteracts`.

/// The x axis of every learning curve.
pub const X_AXIS: &str = "TotalEnvInteracts";

/// One epoch's row: (column, value) in the order of `progress.txt`.
pub type Row = Vec<(String, f64)>;

/// A column of a row.
pub fn value(row: &[(String, f64)], column: &str) -> Option<f64> {
    row.iter().find(|(k, _)| k == column).map(|(_, v)| *v)
}

/// Spinning Up's Performance of a row: `AverageTestEpRet` if present, else `AverageEpRet`.
pub fn performance(row: &[(String, f64)]) -> Option<f64> {
    value(row, "AverageTestEpRet").or_else(|| value(row, "AverageEpRet"))
}
