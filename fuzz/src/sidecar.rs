//! Policy sidecars (the JSON beside each ONNX file): what `Policy::load` does with the text
//! before it looks at the ONNX file (UTF-8, `Sidecar::from_json_str`, `Sidecar::validate`).

use scoutflow_policy::sidecar::{FORMAT, LOCAL_ACTION_BOUND, LOCAL_ACTION_LEN, SidecarIssue};
use scoutflow_policy::{PolicyKind, Sidecar};
use serde_json::Value;

/// Parses the bytes of a sidecar the way `Policy::load` does and checks the result: a sidecar
/// that parses writes out (`to_json_pretty`) to text that parses back to the same sidecar, with
/// the same verdict of `validate` (valid, or the same field at issue); a valid sidecar obeys every rule of
/// `docs/policy-format.md` that needs only the sidecar; an issue names a field.
pub fn parse_and_check(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let sidecar = match Sidecar::from_json_str(text) {
        Ok(s) => s,
        Err(issue) => return named(&issue),
    };
    let verdict = sidecar.validate();
    if let Err(issue) = &verdict {
        named(issue);
    } else {
        valid(&sidecar);
    }
    let written = sidecar.to_json_pretty();
    assert!(
        !written.is_empty(),
        "a parsed sidecar writes out as nothing"
    );
    let back = Sidecar::from_json_str(&written)
        .unwrap_or_else(|i| panic!("written sidecar refused: {i:?}\n{written}"));
    let (a, b) = (json(&sidecar), json(&back));
    assert!(
        close(&a, &b),
        "sidecar changed through to_json_pretty:\n{written}\n{back:?}"
    );
    // The same verdict: valid or not, and the same field named. The reason may quote a number,
    // and a number can come back one ulp off (the `close` above; docs/fuzzing.md, "Findings").
    assert_eq!(
        back.validate().map_err(|i| i.field),
        verdict.map_err(|i| i.field),
        "validate changed its verdict after a round trip"
    );
}

fn json(s: &Sidecar) -> Value {
    serde_json::to_value(s).expect("a sidecar is plain data")
}

/// Whether two JSON values are equal, numbers to one unit in the last place: serde_json (built
/// without its `float_roundtrip` feature, as in the workspace) reads some shortest-form doubles
/// back one ulp off (docs/fuzzing.md, "Findings"); everything else must be exact.
fn close(a: &Value, b: &Value) -> bool {
    match (a, b) {
        (Value::Number(x), Value::Number(y)) if x.is_f64() || y.is_f64() => {
            match (x.as_f64(), y.as_f64()) {
                (Some(x), Some(y)) => x == y || x.to_bits().abs_diff(y.to_bits()) <= 1,
                _ => false,
            }
        }
        (Value::Array(x), Value::Array(y)) => {
            x.len() == y.len() && x.iter().zip(y).all(|(x, y)| close(x, y))
        }
        (Value::Object(x), Value::Object(y)) => {
            x.len() == y.len() && x.iter().all(|(k, v)| y.get(k).is_some_and(|w| close(v, w)))
        }
        _ => a == b,
    }
}

fn named(issue: &SidecarIssue) {
    assert!(
        !issue.field.is_empty() && !issue.reason.is_empty(),
        "{issue:?}"
    );
}

fn valid(s: &Sidecar) {
    assert_eq!(s.format, FORMAT);
    assert!(!s.name.trim().is_empty());
    assert!(
        s.onnx.ends_with(".onnx") && !s.onnx.contains(['/', '\\']),
        "onnx {:?}",
        s.onnx
    );
    assert!(s.sha256.len() == 64 && s.sha256.chars().all(|c| c.is_ascii_hexdigit()));
    assert_eq!(s.input.name, "obs");
    assert!(s.input.size > 0);
    assert!(!s.observation.is_empty());
    let total: usize = s.observation.iter().map(|b| b.count).sum();
    assert_eq!(total, s.input.size, "observation counts");
    for (i, b) in s.observation.iter().enumerate() {
        assert!(!b.name.is_empty() && b.count > 0);
        assert!(
            b.low.is_finite() && b.high.is_finite() && b.low <= b.high,
            "block {i}"
        );
        assert!(
            s.observation[..i].iter().all(|o| o.name != b.name),
            "block {} twice",
            b.name
        );
    }
    match s.kind {
        PolicyKind::Search | PolicyKind::Transit => {
            assert_eq!(s.output.name, "action");
            assert_eq!(s.output.size, LOCAL_ACTION_LEN);
            let (lo, hi) = (s.output.low.expect("low"), s.output.high.expect("high"));
            assert!(
                (lo + LOCAL_ACTION_BOUND).abs() <= 1e-6 && (hi - LOCAL_ACTION_BOUND).abs() <= 1e-6
            );
            assert_eq!(s.room_kinds.is_empty(), s.kind == PolicyKind::Transit);
        }
        PolicyKind::Global => {
            assert_eq!(s.output.name, "logits");
            assert!(s.output.size > 0);
            assert!(s.room_kinds.is_empty());
            if let (Some(lo), Some(hi)) = (s.output.low, s.output.high) {
                assert!(lo < hi);
            }
        }
    }
    assert!(s.training.is_null() || s.training.is_object());
    assert!(s.evaluation.is_null() || s.evaluation.is_object());
}
