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

/// What a chart of runs plots: the x column, the y column (`Performance` is
/// [`performance`]) and whether y is drawn on a log scale.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Axes {
    pub x: &'static str,
    pub y: &'static str,
    pub log_y: bool,
}

/// The learning curve: Performance against `TotalEnvInteracts`.
pub const PERFORMANCE: Axes = Axes {
    x: X_AXIS,
    y: "Performance",
    log_y: false,
};

impl Axes {
    /// The axes for runs that log `row`'s columns. Value iteration (`Sweep`) and policy
    /// iteration (`Iteration`) plan on the model and interact with no environment: their
    /// progress is the max Bellman residual, which falls geometrically (by about γ a sweep),
    /// so it reads as a line on a log scale. Every other algorithm: the learning curve.
    pub fn for_row(row: &[(String, f64)]) -> Axes {
        for x in ["Sweep", "Iteration"] {
            if value(row, x).is_some() && value(row, "MaxResidual").is_some() {
                return Axes {
                    x,
                    y: "MaxResidual",
                    log_y: true,
                };
            }
        }
        PERFORMANCE
    }

    /// A row as a point on these axes (values as logged, not yet on the log scale).
    pub fn point(&self, row: &[(String, f64)]) -> Option<(f64, f64)> {
        let x = value(row, self.x)?;
        let y = if *self == PERFORMANCE {
            performance(row)?
        } else {
            value(row, self.y)?
        };
        (x.is_finite() && y.is_finite()).then_some((x, y))
    }

    /// The chart's title for these axes.
    pub fn title(&self) -> &'static str {
        if self.log_y {
            "Convergence"
        } else {
            "Performance"
        }
    }
}
