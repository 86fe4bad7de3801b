use super::*;
use crate::table::IDENTIFIED_JSON;

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() < 1e-12
}

#[test]
fn samples_cover_the_rise_only() {
    let response = [
        [0.0, 0.0],
        [0.1, 0.1],
        [0.2, 0.3],
        [0.3, 0.45],
        [0.4, 0.52],
        [0.5, 0.5],
    ];
    let s = response_samples(&response, 0.5);
    assert_eq!(s.len(), 4, "{s:?}");
    let expected = [(0.5, 0.2), (0.4, 0.5), (0.2, 0.75), (0.05, 1.4)];
    for (got, (delta, tau)) in s.iter().zip(expected) {
        assert!(close(got.delta, delta) && close(got.tau, tau), "{got:?}");
    }
    // A falling step (0.5 -> 0): differences are negative, tau the same ratio.
    let falling = [[0.0, 0.5], [0.1, 0.4], [0.2, 0.2], [0.3, -0.01]];
    let s = response_samples(&falling, 0.0);
    assert_eq!(s.len(), 3);
    assert!(close(s[0].delta, 0.5) && close(s[0].tau, 0.2));
    assert!(close(s[1].delta, 0.4) && close(s[1].tau, 0.5));
    assert!(response_samples(&[], 1.0).is_empty());
}

#[test]
fn rows_average_between_breakpoints() {
    let bps = [1.0, 0.5, 0.1];
    let samples: Vec<Sample> = [(0.6, 0.2), (0.7, 0.4), (0.3, 0.5), (0.05, 0.9)]
        .iter()
        .map(|&(delta, tau)| Sample { delta, tau })
        .collect();
    let taus = |rule| -> Vec<f64> {
        table_rows("linear", &bps, &samples, rule)
            .unwrap()
            .iter()
            .map(|r| r.tau)
            .collect()
    };
    // Smaller: [0.5, 1) -> row 0.5 (0.3); [0.1, 0.5) and below 0.1 -> row 0.1 (0.7); row 1 has
    // none and copies the nearest row below it.
    assert_eq!(taus(BinRule::Smaller), vec![0.3, 0.3, 0.7]);
    // Larger: [0.5, 1) -> row 1 (0.3); [0.1, 0.5) -> row 0.5 (0.5); below 0.1 -> row 0.1 (0.9).
    assert_eq!(taus(BinRule::Larger), vec![0.3, 0.5, 0.9]);
    // Means are clamped to [0, 1] and rounded to 6 decimals.
    let s = [
        Sample {
            delta: 0.2,
            tau: 1.4,
        },
        Sample {
            delta: 0.7,
            tau: 0.123_456_789,
        },
    ];
    let rows = table_rows("linear", &bps, &s, BinRule::Smaller).unwrap();
    assert_eq!(rows[0].tau, 0.123457);
    assert_eq!(rows[2].tau, 1.0);
    let err = table_rows("angular", &bps, &[], BinRule::Smaller).unwrap_err();
    assert!(err.to_string().contains("`angular`"), "{err}");
}

#[test]
fn identification_reproduces_the_shipped_table() {
    let id = identify(&IrisParams::default()).unwrap();
    let text = id.to_json();
    if std::env::var_os("SCOUTFLOW_BLESS").is_some() {
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../data/response-tables/identified.json"
        );
        std::fs::write(path, &text).unwrap();
    }
    assert_eq!(
        text, IDENTIFIED_JSON,
        "run `scoutflow identify` to regenerate identified.json"
    );
    assert_eq!(id.table, ResponseTable::identified());
    assert_eq!(
        identify(&IrisParams::default()).unwrap(),
        id,
        "identification is deterministic"
    );
    assert!(id.linear_samples > 40 && id.angular_samples > 20, "{id:?}");
}

#[test]
fn identified_table_reproduces_the_iris_step_responses() {
    let id = identify(&IrisParams::default()).unwrap();
    let mut sum_sq = 0.0;
    for fit in &id.fits {
        println!(
            "{} {} -> {}: rms identified {:.4}, paper {:.4}",
            fit.axis.name(),
            fit.from,
            fit.to,
            fit.rms_identified,
            fit.rms_paper
        );
        let step = (fit.to - fit.from).abs();
        // Within 7 % of the step size RMS on every case, and far better than the paper's table.
        assert!(fit.rms_identified < 0.07 * step.max(0.5), "{fit:?}");
        assert!(fit.rms_identified < 0.5 * fit.rms_paper, "{fit:?}");
        sum_sq += fit.rms_identified.powi(2);
    }
    let overall = (sum_sq / id.fits.len() as f64).sqrt();
    println!("overall rms {overall:.4}");
    assert!(overall < 0.045, "{overall}");
    // The paper's rule (larger breakpoint) fits worse on the 0 -> 0.5 steps.
    let larger = identify_with(&IrisParams::default(), BinRule::Larger).unwrap();
    assert!(larger.fits[1].rms_identified > id.fits[1].rms_identified);
}

#[test]
fn comparison_has_every_model() {
    let series = comparison(Axis::Linear, 0.0, 0.5, 3.0);
    let names: Vec<&str> = series.iter().map(|(n, _)| n.as_str()).collect();
    assert_eq!(
        names,
        [
            "basic",
            "approximate (identified table)",
            "approximate (paper's table)",
            "iris"
        ]
    );
    assert_eq!(series[0].1.len(), 31);
    assert_eq!(series[0].1[1], [0.1, 0.5]);
    assert_eq!(series[3].1.len(), 301);
    let angular = comparison(Axis::Angular, 0.0, 0.5, 3.0);
    assert_eq!(angular[0].1[1], [0.1, 0.5]);
    assert!(
        angular[3].1.iter().any(|p| p[1] > 0.5),
        "iris overshoots the yaw-rate step"
    );
}
