//! `scoutflow identify`: derive the approximate model's response table from the iris model's step
//! responses (the paper's section 4.2.1 procedure), write it, and plot the step responses of every
//! model (`docs/step-response-linear.png`, `docs/step-response-angular.png`).

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use scoutflow_render::{Chart, Series, render_chart};
use scoutflow_vehicle::identify::{self, Axis, Identification};
use scoutflow_vehicle::{IrisParams, ResponseTable};

/// Arguments of `scoutflow identify`.
#[derive(clap::Args, Debug)]
pub struct IdentifyArgs {
    /// Where to write the identified response table.
    #[arg(long, default_value = "data/response-tables/identified.json")]
    pub table_out: PathBuf,
    /// Folder for the step-response plots (step-response-linear.png, step-response-angular.png).
    #[arg(long, default_value = "docs")]
    pub plot_dir: PathBuf,
    /// Recompute and fail if the result differs from the file at --table-out; write nothing.
    #[arg(long)]
    pub check: bool,
}

/// Length of the plotted step responses, seconds.
const PLOT_DURATION_S: f64 = 5.0;

/// Runs `scoutflow identify`.
pub fn run(args: &IdentifyArgs) -> anyhow::Result<()> {
    let id = identify::identify(&IrisParams::default()).context("identification failed")?;
    let text = id.to_json();
    if args.check {
        check(&args.table_out, &text)?;
        println!("{} is up to date", args.table_out.display());
        print_summary(&id);
        return Ok(());
    }
    if let Some(dir) = args
        .table_out
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
    {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    }
    std::fs::write(&args.table_out, &text)
        .with_context(|| format!("cannot write {}", args.table_out.display()))?;
    println!("wrote {}", args.table_out.display());
    std::fs::create_dir_all(&args.plot_dir)
        .with_context(|| format!("cannot create {}", args.plot_dir.display()))?;
    for axis in [Axis::Linear, Axis::Angular] {
        let path = args
            .plot_dir
            .join(format!("step-response-{}.png", axis.name()));
        let png = render_chart(&step_chart(axis))
            .with_context(|| format!("cannot draw {}", path.display()))?;
        std::fs::write(&path, png).with_context(|| format!("cannot write {}", path.display()))?;
        println!("wrote {}", path.display());
    }
    print_summary(&id);
    Ok(())
}

/// Fails unless `path` holds exactly `expected` (line endings aside).
fn check(path: &Path, expected: &str) -> anyhow::Result<()> {
    let found = std::fs::read_to_string(path)
        .with_context(|| format!("cannot read {} to check it", path.display()))?;
    if found.replace("\r\n", "\n") == expected {
        return Ok(());
    }
    let detail = match (
        ResponseTable::from_json(&found),
        ResponseTable::from_json(expected),
    ) {
        (Ok(old), Ok(new)) if old == new => {
            "rows agree; the text (source line or layout) differs".to_string()
        }
        (Ok(old), Ok(new)) => first_difference(&old, &new),
        (Err(e), _) => format!("the file is not a valid table: {e}"),
        (_, Err(e)) => format!("the recomputed table is invalid: {e}"),
    };
    bail!(
        "{} differs from a fresh identification ({detail}); run `scoutflow identify` to regenerate it",
        path.display()
    )
}

fn first_difference(old: &ResponseTable, new: &ResponseTable) -> String {
    for (name, a, b) in [
        ("linear", &old.linear, &new.linear),
        ("angular", &old.angular, &new.angular),
    ] {
        if a.len() != b.len() {
            return format!("{name} table has {} rows, expected {}", a.len(), b.len());
        }
        if let Some((i, (x, y))) = a
            .iter()
            .zip(b.iter())
            .enumerate()
            .find(|(_, (x, y))| x != y)
        {
            return format!(
                "{name} row {i}: file delta {} tau {}, recomputed delta {} tau {}",
                x.delta, x.tau, y.delta, y.tau
            );
        }
    }
    "tables differ".to_string()
}

/// The chart of the 0 -> 0.5 step on `axis` for every model, with the setpoint dashed.
fn step_chart(axis: Axis) -> Chart {
    let (from, to) = (0.0, 0.5);
    let responses = identify::comparison(axis, from, to, PLOT_DURATION_S);
    let iris_note = responses
        .iter()
        .find(|(name, _)| name == "iris")
        .map(|(_, r)| {
            let (t90, overshoot) = identify::rise_and_overshoot(r, from, to);
            format!(" - iris: 90 % at {t90:.2} s, overshoot {overshoot:.1} %")
        })
        .unwrap_or_default();
    let (what, unit) = match axis {
        Axis::Linear => ("Linear step response, body x", "m/s"),
        Axis::Angular => ("Angular step response, yaw rate", "rad/s"),
    };
    let mut series: Vec<Series> = responses
        .into_iter()
        .map(|(label, points)| Series {
            label,
            points,
            dashed: false,
        })
        .collect();
    series.push(Series {
        label: "setpoint".to_string(),
        points: vec![[0.0, to], [PLOT_DURATION_S, to]],
        dashed: true,
    });
    Chart {
        title: format!("{what} {from} -> {to} {unit}{iris_note}"),
        x_label: "time (s)".to_string(),
        y_label: format!(
            "{} ({unit})",
            if axis == Axis::Linear {
                "velocity"
            } else {
                "yaw rate"
            }
        ),
        series,
        size_px: (960, 540),
    }
}

fn print_summary(id: &Identification) {
    let rows = |name: &str, rows: &[scoutflow_vehicle::TableRow]| {
        let cells: Vec<String> = rows
            .iter()
            .map(|r| format!("{}:{:.4}", r.delta, r.tau))
            .collect();
        println!("{name} table (delta:tau): {}", cells.join(" "));
    };
    println!(
        "identified from {} linear and {} angular samples",
        id.linear_samples, id.angular_samples
    );
    rows("linear", &id.table.linear);
    rows("angular", &id.table.angular);
    println!("RMS error vs iris over 4 s at 0.1 s (identified table / paper's table):");
    for fit in &id.fits {
        println!(
            "  {:<7} {:>4} -> {:<4} {:.4} / {:.4}",
            fit.axis.name(),
            fit.from,
            fit.to,
            fit.rms_identified,
            fit.rms_paper
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let dir =
            std::env::temp_dir().join(format!("scoutflow-identify-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    #[test]
    fn writes_table_and_plots_then_checks_clean() {
        let dir = scratch("write");
        let args = IdentifyArgs {
            table_out: dir.join("t/identified.json"),
            plot_dir: dir.join("plots"),
            check: false,
        };
        run(&args).unwrap();
        let text = std::fs::read_to_string(&args.table_out).unwrap();
        assert_eq!(
            ResponseTable::from_json(&text).unwrap(),
            ResponseTable::identified()
        );
        for name in ["step-response-linear.png", "step-response-angular.png"] {
            let png = std::fs::read(args.plot_dir.join(name)).unwrap();
            assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n", "{name}");
        }
        run(&IdentifyArgs {
            check: true,
            ..args
        })
        .unwrap();
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn check_refuses_a_stale_table_and_writes_nothing() {
        let dir = scratch("check");
        let table_out = dir.join("identified.json");
        std::fs::write(&table_out, ResponseTable::paper().to_json("stale")).unwrap();
        let args = IdentifyArgs {
            table_out: table_out.clone(),
            plot_dir: dir.join("p"),
            check: true,
        };
        let err = format!("{:#}", run(&args).unwrap_err());
        assert!(
            err.contains("differs") && err.contains("linear row 0"),
            "{err}"
        );
        assert!(!dir.join("p").exists());
        assert_eq!(
            std::fs::read_to_string(&table_out).unwrap(),
            ResponseTable::paper().to_json("stale")
        );
        let missing = IdentifyArgs {
            table_out: dir.join("none.json"),
            plot_dir: dir.join("p"),
            check: true,
        };
        assert!(format!("{:#}", run(&missing).unwrap_err()).contains("cannot read"));
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn shipped_table_is_current() {
        let path =
            Path::new(env!("CARGO_MANIFEST_DIR")).join("data/response-tables/identified.json");
        let text = identify::identify(&IrisParams::default())
            .unwrap()
            .to_json();
        check(&path, &text).unwrap();
    }

    #[test]
    fn charts_have_every_model_and_the_setpoint() {
        let chart = step_chart(Axis::Angular);
        let labels: Vec<&str> = chart.series.iter().map(|s| s.label.as_str()).collect();
        assert_eq!(labels.len(), 5);
        assert_eq!(labels[4], "setpoint");
        assert!(chart.series[4].dashed && !chart.series[0].dashed);
        assert!(chart.title.contains("overshoot"), "{}", chart.title);
    }
}
