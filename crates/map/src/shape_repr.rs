//! How [`ShapeSpec`] is written in a file.
//!
//! serde's derived form of an externally tagged enum is, in `serde_yaml_ng`, a YAML tag
//! (`shape: !box {...}`), which JSON and JSON-schema tools cannot read. Map files instead write
//! the variant as the only key of a mapping (`shape: {box: {...}}`), which is also serde's
//! JSON form of the same enum. This module holds that mapping and the conversions.

use serde::{Deserialize, Serialize};

use crate::model::{ShapeSpec, Vec2};

/// The `box` variant's fields.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoxRepr {
    /// Centre, metres.
    pub center: Vec2,
    /// Full side lengths, metres.
    pub size: Vec2,
    /// Rotation counter-clockwise, radians.
    #[serde(default)]
    pub yaw_rad: f64,
}

/// The `polygon` variant's fields.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PolygonRepr {
    /// The vertices, metres.
    pub points: Vec<Vec2>,
}

/// A shape as written: a mapping with exactly one of the two keys.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ShapeRepr {
    /// A rotated rectangle.
    #[serde(rename = "box", default, skip_serializing_if = "Option::is_none")]
    pub box_: Option<BoxRepr>,
    /// A convex polygon.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub polygon: Option<PolygonRepr>,
}

impl TryFrom<ShapeRepr> for ShapeSpec {
    type Error = &'static str;

    fn try_from(repr: ShapeRepr) -> Result<Self, Self::Error> {
        match (repr.box_, repr.polygon) {
            (Some(b), None) => Ok(ShapeSpec::Box {
                center: b.center,
                size: b.size,
                yaw_rad: b.yaw_rad,
            }),
            (None, Some(p)) => Ok(ShapeSpec::Polygon { points: p.points }),
            (Some(_), Some(_)) => Err("a shape is either `box` or `polygon`, not both"),
            (None, None) => Err("a shape needs one key, `box` or `polygon`"),
        }
    }
}

impl From<ShapeSpec> for ShapeRepr {
    fn from(shape: ShapeSpec) -> Self {
        match shape {
            ShapeSpec::Box {
                center,
                size,
                yaw_rad,
            } => ShapeRepr {
                box_: Some(BoxRepr {
                    center,
                    size,
                    yaw_rad,
                }),
                polygon: None,
            },
            ShapeSpec::Polygon { points } => ShapeRepr {
                box_: None,
                polygon: Some(PolygonRepr { points }),
            },
        }
    }
}
