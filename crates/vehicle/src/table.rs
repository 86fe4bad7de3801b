//! Response tables of the `approximate` model (the paper's section 4.2.1 transition tables).

use serde::{Deserialize, Serialize};

use crate::VehicleError;

/// The identified table (`data/response-tables/identified.json`, written by `scoutflow identify`).
pub const IDENTIFIED_JSON: &str = include_str!("../../../data/response-tables/identified.json");
/// The paper's printed table (`data/response-tables/paper.json`), as reference data.
pub const PAPER_JSON: &str = include_str!("../../../data/response-tables/paper.json");

/// One row: for a remaining difference of at least `delta`, the response coefficient `tau`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TableRow {
    /// Remaining difference |v_des - v| this row starts at (m/s linear, rad/s angular).
    pub delta: f64,
    /// Fraction of the remaining difference closed in one 0.1 s step, in [0, 1].
    pub tau: f64,
}

/// A linear table (body x and y) and an angular table (yaw rate), rows by strictly decreasing
/// delta.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ResponseTable {
    /// Rows for body x and body y, deltas in m/s.
    pub linear: Vec<TableRow>,
    /// Rows for the yaw rate, deltas in rad/s.
    pub angular: Vec<TableRow>,
}

/// The file form: the table plus where its numbers come from.
#[derive(Deserialize)]
struct TableFile {
    #[serde(default, rename = "source")]
    _source: String,
    linear: Vec<TableRow>,
    angular: Vec<TableRow>,
}

impl ResponseTable {
    /// Parses and validates a table file (`{"source": ..., "linear": [{"delta", "tau"}, ...],
    /// "angular": [...]}`; `source` and any other field are informative only).
    pub fn from_json(text: &str) -> Result<Self, VehicleError> {
        let file: TableFile = serde_json::from_str(text)?;
        let table = Self {
            linear: file.linear,
            angular: file.angular,
        };
        table.validate()?;
        Ok(table)
    }

    /// Writes the table file form with the given `source` line: JSON, one row per line, numbers in
    /// their shortest round-trip form, newline at the end.
    pub fn to_json(&self, source: &str) -> String {
        let rows = |rows: &[TableRow]| {
            rows.iter()
                .map(|r| format!("    {{ \"delta\": {:?}, \"tau\": {:?} }}", r.delta, r.tau))
                .collect::<Vec<_>>()
                .join(",\n")
        };
        // Serialising a string cannot fail.
        let source = serde_json::to_string(source).unwrap_or_default();
        format!(
            "{{\n  \"source\": {source},\n  \"linear\": [\n{}\n  ],\n  \"angular\": [\n{}\n  ]\n}}\n",
            rows(&self.linear),
            rows(&self.angular)
        )
    }

    /// Checks both tables: non-empty, finite, delta > 0, tau in [0, 1], deltas strictly
    /// decreasing.
    pub fn validate(&self) -> Result<(), VehicleError> {
        validate_rows("linear", &self.linear)?;
        validate_rows("angular", &self.angular)
    }

    /// The identified table shipped in `data/response-tables/identified.json` (the default).
    pub fn identified() -> Self {
        // The embedded file is checked by a unit test; the fallback (tau = 1, the basic model's
        // response) is unreachable in a tested build.
        Self::from_json(IDENTIFIED_JSON).unwrap_or_else(|_| Self::instant())
    }

    /// The paper's printed table (`data/response-tables/paper.json`), read as a move toward the
    /// setpoint (see `docs/vehicle-models.md`).
    pub fn paper() -> Self {
        Self::from_json(PAPER_JSON).unwrap_or_else(|_| Self::instant())
    }

    /// A one-row table with tau = 1: the setpoint is met in one step, like the `basic` model.
    pub fn instant() -> Self {
        let row = vec![TableRow {
            delta: 1.0,
            tau: 1.0,
        }];
        Self {
            linear: row.clone(),
            angular: row,
        }
    }

    /// The linear response coefficient for a remaining difference `diff` (sign ignored).
    pub fn linear_tau(&self, diff: f64) -> f64 {
        lookup(&self.linear, diff)
    }

    /// The angular response coefficient for a remaining difference `diff` (sign ignored).
    pub fn angular_tau(&self, diff: f64) -> f64 {
        lookup(&self.angular, diff)
    }
}

/// The row with the largest delta <= |diff|; the smallest row where |diff| is below every delta.
/// Rows are sorted by decreasing delta. An empty table gives 0 (no response); NaN gives the
/// smallest row.
fn lookup(rows: &[TableRow], diff: f64) -> f64 {
    let d = diff.abs();
    rows.iter()
        .find(|r| r.delta <= d)
        .or(rows.last())
        .map_or(0.0, |r| r.tau)
}

fn validate_rows(table: &'static str, rows: &[TableRow]) -> Result<(), VehicleError> {
    if rows.is_empty() {
        return Err(VehicleError::EmptyTable { table });
    }
    for (row, r) in rows.iter().enumerate() {
        if !r.delta.is_finite() || !r.tau.is_finite() {
            return Err(VehicleError::NotFinite {
                table,
                row,
                delta: r.delta,
                tau: r.tau,
            });
        }
        if r.delta <= 0.0 {
            return Err(VehicleError::NonPositiveDelta {
                table,
                row,
                delta: r.delta,
            });
        }
        if !(0.0..=1.0).contains(&r.tau) {
            return Err(VehicleError::TauOutOfRange {
                table,
                row,
                tau: r.tau,
            });
        }
        if row > 0 && r.delta >= rows[row - 1].delta {
            let previous = rows[row - 1].delta;
            return Err(VehicleError::NotSorted {
                table,
                row,
                delta: r.delta,
                previous,
            });
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rows(pairs: &[(f64, f64)]) -> Vec<TableRow> {
        pairs
            .iter()
            .map(|&(delta, tau)| TableRow { delta, tau })
            .collect()
    }

    #[test]
    fn shipped_tables_parse() {
        let paper = ResponseTable::from_json(PAPER_JSON).unwrap();
        assert_eq!(paper.linear.len(), 14);
        assert_eq!(paper.angular.len(), 7);
        assert_eq!(
            paper.linear[0],
            TableRow {
                delta: 1.0,
                tau: 0.1080
            }
        );
        assert_eq!(
            paper.linear[13],
            TableRow {
                delta: 0.05,
                tau: 0.00156
            }
        );
        assert_eq!(
            paper.angular[0],
            TableRow {
                delta: 1.0,
                tau: 0.3486
            }
        );
        assert_eq!(
            paper.angular[6],
            TableRow {
                delta: 0.05,
                tau: 0.02697
            }
        );
        let identified = ResponseTable::from_json(IDENTIFIED_JSON).unwrap();
        assert_eq!(identified.linear.len(), 14);
        assert_eq!(identified.angular.len(), 7);
        assert_ne!(ResponseTable::identified(), ResponseTable::instant());
    }

    #[test]
    fn lookup_takes_the_largest_delta_not_above_the_difference() {
        let t = ResponseTable {
            linear: rows(&[(1.0, 0.9), (0.5, 0.5), (0.1, 0.2)]),
            angular: rows(&[(0.3, 0.7)]),
        };
        assert_eq!(t.linear_tau(2.0), 0.9);
        assert_eq!(t.linear_tau(1.0), 0.9);
        assert_eq!(t.linear_tau(0.99), 0.5);
        assert_eq!(t.linear_tau(-0.5), 0.5);
        assert_eq!(t.linear_tau(0.3), 0.2);
        assert_eq!(t.linear_tau(0.1), 0.2);
        // Below the smallest delta: the smallest row.
        assert_eq!(t.linear_tau(0.01), 0.2);
        assert_eq!(t.linear_tau(0.0), 0.2);
        assert_eq!(t.angular_tau(0.01), 0.7);
    }

    #[test]
    fn json_round_trip() {
        let t = ResponseTable::paper();
        let text = t.to_json("a \"quoted\" source");
        assert!(
            text.contains(r#"{ "delta": 0.55, "tau": 0.04407 },"#),
            "{text}"
        );
        assert!(
            text.contains(r#""source": "a \"quoted\" source","#),
            "{text}"
        );
        let back = ResponseTable::from_json(&text).unwrap();
        assert_eq!(back, t);
    }

    #[test]
    fn bad_tables_are_refused_with_clear_errors() {
        let cases = [
            (
                r#"{"linear": [], "angular": [{"delta": 1, "tau": 0.5}]}"#,
                "`linear` has no rows",
            ),
            (
                r#"{"linear": [{"delta": 1, "tau": 0.5}], "angular": [{"delta": 0, "tau": 0.5}]}"#,
                "`angular` row 0: delta 0 must be positive",
            ),
            (
                r#"{"linear": [{"delta": 1, "tau": 1.5}], "angular": [{"delta": 1, "tau": 0.5}]}"#,
                "`linear` row 0: tau 1.5 must lie in [0, 1]",
            ),
            (
                r#"{"linear": [{"delta": 1, "tau": -0.1}], "angular": [{"delta": 1, "tau": 0.5}]}"#,
                "tau -0.1 must lie in [0, 1]",
            ),
            (
                r#"{"linear": [{"delta": 0.5, "tau": 0.1}, {"delta": 0.7, "tau": 0.1}],
                    "angular": [{"delta": 1, "tau": 0.5}]}"#,
                "`linear` row 1: delta 0.7 must be smaller than the row above (0.5)",
            ),
            (
                r#"{"linear": [{"delta": 0.5, "tau": 0.1}, {"delta": 0.5, "tau": 0.1}],
                    "angular": [{"delta": 1, "tau": 0.5}]}"#,
                "strictly decreasing",
            ),
            (
                r#"{"linear": [{"delta": 1, "tau": 0.5}]}"#,
                "missing field `angular`",
            ),
            (
                r#"{"linear": [{"delta": "x", "tau": 0.5}], "angular": []}"#,
                "not valid JSON",
            ),
            ("not json", "not valid JSON"),
        ];
        for (text, expected) in cases {
            let err = ResponseTable::from_json(text).unwrap_err().to_string();
            assert!(err.contains(expected), "{text}: {err}");
        }
        // Non-finite numbers can only arise in code (JSON has none); validate catches them.
        let t = ResponseTable {
            linear: rows(&[(f64::NAN, 0.5)]),
            angular: rows(&[(1.0, 0.5)]),
        };
        assert!(t.validate().unwrap_err().to_string().contains("not finite"));
    }
}
