//! `maps/map.schema.json` describes exactly what the loader's `MapSpec` reads: the same keys at
//! every level, the same required keys, the same defaults.

use serde_json::{Value, json};

use scoutflow_map::MapSpec;

fn schema() -> Value {
    let text = include_str!("../../../maps/map.schema.json");
    match serde_json::from_str(text) {
        Ok(v) => v,
        Err(e) => panic!("map.schema.json is not JSON: {e}"),
    }
}

/// A map with every optional field present.
fn full() -> Value {
    json!({
        "name": "full",
        "description": "every field",
        "wall_thickness_m": 0.2,
        "max_room_size_m": 8.0,
        "rooms": [{"id": "r0", "min": [0.0, 0.0], "max": [8.0, 8.0], "kind": "one-obstacle"}],
        "walls": [{"id": "w", "from": [1.0, 1.0], "to": [1.0, 3.0]}],
        "obstacles": [
            {"id": "b", "shape": {"box": {"center": [4.0, 4.0], "size": [1.0, 1.0], "yaw_rad": 0.5}}},
            {"id": "p", "shape": {"polygon": {"points": [[6.0, 6.0], [7.0, 6.0], [7.0, 7.0]]}}}
        ],
        "doors": [{"id": "d", "rooms": ["r0", "r1"], "center": [8.0, 4.0], "width_m": 1.5}],
        "starts": [{"position": [2.0, 6.0], "yaw_rad": 1.0}]
    })
}

fn keys(v: &Value) -> Vec<String> {
    let Some(obj) = v.as_object() else {
        panic!("not an object: {v}");
    };
    let mut k: Vec<String> = obj.keys().cloned().collect();
    k.sort();
    k
}

fn def<'a>(schema: &'a Value, name: &str) -> &'a Value {
    &schema["$defs"][name]
}

#[test]
fn keys_match_at_every_level() {
    let s = schema();
    // What serde writes back is what the schema lists, level by level.
    let spec: MapSpec = serde_json::from_value(full()).unwrap();
    let back = serde_json::to_value(&spec).unwrap();
    assert_eq!(
        back,
        full(),
        "serde round trip keeps every field and the shape form"
    );
    assert_eq!(keys(&back), keys(&s["properties"]));
    for (field, def_name) in [
        ("rooms", "room"),
        ("walls", "wall"),
        ("obstacles", "obstacle"),
        ("doors", "door"),
        ("starts", "start"),
    ] {
        assert_eq!(
            keys(&back[field][0]),
            keys(&def(&s, def_name)["properties"]),
            "{field}"
        );
        assert_eq!(
            s["properties"][field]["items"]["$ref"],
            format!("#/$defs/{def_name}")
        );
    }
    let shapes = def(&s, "shape")["oneOf"].as_array().unwrap();
    let b = &shapes[0]["properties"]["box"]["properties"];
    let p = &shapes[1]["properties"]["polygon"]["properties"];
    assert_eq!(keys(&back["obstacles"][0]["shape"]["box"]), keys(b));
    assert_eq!(keys(&back["obstacles"][1]["shape"]["polygon"]), keys(p));
    let kinds = def(&s, "room")["properties"]["kind"]["enum"].clone();
    assert_eq!(kinds, json!(["empty", "one-obstacle", "general"]));
}

/// Each key the schema requires is one serde cannot do without, and every other key has the
/// default the schema states.
#[test]
fn required_keys_and_defaults_match() {
    let s = schema();
    let minimal = json!({
        "name": "m",
        "rooms": [{"id": "r0", "min": [0, 0], "max": [8, 8]}],
        "obstacles": [{"id": "b", "shape": {"box": {"center": [4, 4], "size": [1, 1]}}}],
        "doors": [{"id": "d", "rooms": ["r0", "r1"], "center": [8, 4], "width_m": 1.5}],
        "walls": [{"id": "w", "from": [1, 1], "to": [1, 3]}],
        "starts": [{"position": [2, 6]}]
    });
    let spec: MapSpec = serde_json::from_value(minimal.clone()).unwrap();
    let back = serde_json::to_value(&spec).unwrap();
    let props = &s["properties"];
    for key in ["description", "wall_thickness_m", "max_room_size_m"] {
        assert_eq!(back[key], props[key]["default"], "{key}");
    }
    assert_eq!(
        back["rooms"][0]["kind"],
        def(&s, "room")["properties"]["kind"]["default"]
    );
    assert_eq!(back["starts"][0]["yaw_rad"], json!(0.0));
    assert_eq!(
        def(&s, "start")["properties"]["yaw_rad"]["default"],
        json!(0.0)
    );
    let box_def = &def(&s, "shape")["oneOf"][0]["properties"]["box"];
    assert_eq!(back["obstacles"][0]["shape"]["box"]["yaw_rad"], json!(0.0));
    assert_eq!(box_def["properties"]["yaw_rad"]["default"], json!(0.0));

    // Dropping a required key fails in serde; the schema requires exactly those.
    let check = |path: &[&str], required: &Value| {
        let mut req: Vec<String> = required
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_str().unwrap().to_string())
            .collect();
        req.sort();
        let mut serde_required = Vec::new();
        let mut obj = &minimal;
        for p in path {
            obj = if let Ok(i) = p.parse::<usize>() {
                &obj[i]
            } else {
                &obj[*p]
            };
        }
        for key in keys(obj) {
            let mut doc = minimal.clone();
            let mut target = &mut doc;
            for p in path {
                target = if let Ok(i) = p.parse::<usize>() {
                    &mut target[i]
                } else {
                    &mut target[*p]
                };
            }
            target.as_object_mut().unwrap().remove(&key);
            if serde_json::from_value::<MapSpec>(doc).is_err() {
                serde_required.push(key);
            }
        }
        assert_eq!(serde_required, req, "{path:?}");
    };
    check(&[], &s["required"]);
    check(&["rooms", "0"], &def(&s, "room")["required"]);
    check(&["walls", "0"], &def(&s, "wall")["required"]);
    check(&["obstacles", "0"], &def(&s, "obstacle")["required"]);
    check(&["doors", "0"], &def(&s, "door")["required"]);
    check(&["starts", "0"], &def(&s, "start")["required"]);
    check(&["obstacles", "0", "shape", "box"], &box_def["required"]);
}

#[test]
fn unknown_keys_are_refused_like_the_schema_does() {
    let s = schema();
    for name in ["room", "wall", "obstacle", "door", "start"] {
        assert_eq!(
            def(&s, name)["additionalProperties"],
            json!(false),
            "{name}"
        );
    }
    assert_eq!(s["additionalProperties"], json!(false));
    let mut doc = full();
    doc["obstacles"][0]["shape"]["box"]["colour"] = json!("red");
    assert!(serde_json::from_value::<MapSpec>(doc).is_err());
    let mut doc = full();
    doc["obstacles"][0]["shape"]["cylinder"] = json!({});
    assert!(serde_json::from_value::<MapSpec>(doc).is_err());
}
