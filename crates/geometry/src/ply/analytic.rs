//! The `comment analytic_cap` line, both ways: the exact cap shape a mesh
//! renders, as words the reader turns back into the same [`Cap`].

use std::collections::HashMap;

use crate::shape::{Cap, CapShape};

/// `cylinder radius_mm=… height_mm=… gap_mm=…` etc. (`{}` prints the
/// shortest string that reads back exactly).
pub(super) fn analytic_words(c: &Cap) -> String {
    match c.shape {
        CapShape::Cylinder {
            radius_mm,
            height_mm,
        } => {
            format!(
                "cylinder radius_mm={radius_mm} height_mm={height_mm} gap_mm={}",
                c.gap_mm
            )
        }
        CapShape::Dome {
            radius_mm,
            height_mm,
        } => {
            format!(
                "dome radius_mm={radius_mm} height_mm={height_mm} gap_mm={}",
                c.gap_mm
            )
        }
        CapShape::Box { size_mm: [x, y, z] } => {
            format!("box size_mm={x},{y},{z} gap_mm={}", c.gap_mm)
        }
        CapShape::Frustum {
            bottom_radius_mm,
            top_radius_mm,
            height_mm,
        } => format!(
            "frustum bottom_radius_mm={bottom_radius_mm} top_radius_mm={top_radius_mm} height_mm={height_mm} gap_mm={}",
            c.gap_mm
        ),
    }
}

pub(super) fn parse_analytic(words: &[&str], lno: usize) -> Result<Cap, String> {
    let bad = |m: String| format!("line {lno}: `comment analytic_cap`: {m}");
    let mut kv: HashMap<&str, &str> = HashMap::new();
    for w in words.iter().skip(1) {
        let (k, v) = w
            .split_once('=')
            .ok_or_else(|| bad(format!("expected KEY=VALUE, got `{w}`")))?;
        kv.insert(k, v);
    }
    let num = |k: &str| -> Result<f64, String> {
        let v = kv.get(k).ok_or_else(|| bad(format!("missing `{k}=`")))?;
        v.parse::<f64>()
            .map_err(|_| bad(format!("`{k}={v}` is not a number")))
    };
    let shape = match words.first().copied() {
        Some("cylinder") => CapShape::Cylinder {
            radius_mm: num("radius_mm")?,
            height_mm: num("height_mm")?,
        },
        Some("dome") => CapShape::Dome {
            radius_mm: num("radius_mm")?,
            height_mm: num("height_mm")?,
        },
        Some("box") => {
            let v = kv
                .get("size_mm")
                .ok_or_else(|| bad("missing `size_mm=X,Y,Z`".into()))?;
            let p: Vec<f64> = v
                .split(',')
                .map(|x| x.parse::<f64>())
                .collect::<Result<_, _>>()
                .map_err(|_| bad(format!("`size_mm={v}` is not X,Y,Z")))?;
            if p.len() != 3 {
                return Err(bad(format!("`size_mm={v}` is not X,Y,Z")));
            }
            CapShape::Box {
                size_mm: [p[0], p[1], p[2]],
            }
        }
        Some("frustum") => CapShape::Frustum {
            bottom_radius_mm: num("bottom_radius_mm")?,
            top_radius_mm: num("top_radius_mm")?,
            height_mm: num("height_mm")?,
        },
        other => {
            return Err(bad(format!(
                "unknown shape {other:?} (cylinder | dome | box | frustum)"
            )))
        }
    };
    Cap::new(shape, num("gap_mm")?).map_err(|e| bad(e.to_string()))
}
