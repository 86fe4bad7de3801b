//! Errors of the vehicle crate.

/// Why a model name or a response table was refused.
#[derive(Debug, thiserror::Error)]
pub enum VehicleError {
    /// A model name that is not one of `basic`, `approximate`, `iris`.
    #[error("unknown vehicle model `{0}` (valid names: basic, approximate, iris)")]
    UnknownModel(String),
    /// The response-table text is not valid JSON of the expected shape.
    #[error("response table is not valid JSON: {0}")]
    Json(#[from] serde_json::Error),
    /// A table (`linear` or `angular`) has no rows.
    #[error("response table `{table}` has no rows")]
    EmptyTable {
        /// Which table.
        table: &'static str,
    },
    /// A row holds a NaN or infinite number.
    #[error("response table `{table}` row {row}: delta {delta} / tau {tau} is not finite")]
    NotFinite {
        /// Which table.
        table: &'static str,
        /// Row index, from 0.
        row: usize,
        /// The row's delta.
        delta: f64,
        /// The row's tau.
        tau: f64,
    },
    /// A row's delta is zero or negative.
    #[error("response table `{table}` row {row}: delta {delta} must be positive")]
    NonPositiveDelta {
        /// Which table.
        table: &'static str,
        /// Row index, from 0.
        row: usize,
        /// The offending delta.
        delta: f64,
    },
    /// A row's response coefficient lies outside [0, 1].
    #[error("response table `{table}` row {row}: tau {tau} must lie in [0, 1]")]
    TauOutOfRange {
        /// Which table.
        table: &'static str,
        /// Row index, from 0.
        row: usize,
        /// The offending tau.
        tau: f64,
    },
    /// The rows are not sorted by strictly decreasing delta.
    #[error(
        "response table `{table}` row {row}: delta {delta} must be smaller than the row above \
         ({previous}); rows go by strictly decreasing delta, as printed in the paper"
    )]
    NotSorted {
        /// Which table.
        table: &'static str,
        /// Row index, from 0.
        row: usize,
        /// The row's delta.
        delta: f64,
        /// The delta of the row above.
        previous: f64,
    },
    /// Identification found no usable samples for a table.
    #[error("identification found no usable step-response samples for the `{0}` table")]
    NoSamples(&'static str),
}
