//! Lists the operators of ONNX files: per file, each node's op type, inputs, outputs and
//! attributes, then the count per op type (what the deterministic path must translate).
//!
//! ```text
//! cargo run -p scoutflow-policy --example onnx_ops -- policies/*.onnx
//! ```
//!
//! `--summary` prints only the counts. Exits 1 when a file cannot be read or decoded.

use std::collections::BTreeMap;
use std::process::ExitCode;

use prost::Message;
use tract_onnx::pb;

fn attribute(a: &pb::AttributeProto) -> String {
    let value = if !a.ints.is_empty() {
        format!("{:?}", a.ints)
    } else if !a.floats.is_empty() {
        format!("{:?}", a.floats)
    } else if a.r#type == pb::attribute_proto::AttributeType::Float as i32 {
        format!("{}", a.f)
    } else if a.r#type == pb::attribute_proto::AttributeType::Tensor as i32 {
        let t = a.t.as_ref();
        format!(
            "tensor {:?} type {}",
            t.map(|t| t.dims.clone()).unwrap_or_default(),
            t.map_or(0, |t| t.data_type)
        )
    } else if !a.s.is_empty() {
        String::from_utf8_lossy(&a.s).into_owned()
    } else {
        format!("{}", a.i)
    };
    format!("{}={value}", a.name)
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let summary = args.iter().any(|a| a == "--summary");
    let mut failed = false;
    for path in args.iter().filter(|a| !a.starts_with("--")) {
        let model = match std::fs::read(path)
            .map_err(|e| e.to_string())
            .and_then(|b| pb::ModelProto::decode(b.as_slice()).map_err(|e| e.to_string()))
        {
            Ok(m) => m,
            Err(e) => {
                eprintln!("{path}: {e}");
                failed = true;
                continue;
            }
        };
        let Some(graph) = model.graph.as_ref() else {
            eprintln!("{path}: no graph");
            failed = true;
            continue;
        };
        let opset: Vec<String> = model
            .opset_import
            .iter()
            .map(|o| format!("{}:{}", o.domain, o.version))
            .collect();
        println!(
            "{path} (opset {}, producer {})",
            opset.join(","),
            model.producer_name
        );
        let mut counts: BTreeMap<&str, usize> = BTreeMap::new();
        for n in &graph.node {
            *counts.entry(n.op_type.as_str()).or_default() += 1;
            if !summary {
                let attrs: Vec<String> = n.attribute.iter().map(attribute).collect();
                println!(
                    "  {} {:?} -> {:?} {}",
                    n.op_type,
                    n.input,
                    n.output,
                    attrs.join(" ")
                );
            }
        }
        if !summary {
            for t in &graph.initializer {
                println!("  init {} {:?} type {}", t.name, t.dims, t.data_type);
            }
        }
        let counts: Vec<String> = counts.iter().map(|(k, v)| format!("{k} {v}")).collect();
        println!("  ops: {}", counts.join(", "));
    }
    if failed {
        ExitCode::FAILURE
    } else {
        ExitCode::SUCCESS
    }
}
