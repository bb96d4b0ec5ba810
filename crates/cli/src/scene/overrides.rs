//! The command-line overrides of a scene, applied to its TOML table before
//! the keys are read: `--set KEY=VALUE` and `--concentration F`.

use anyhow::{bail, Result};

/// `KEY=VALUE` with a dotted key; VALUE is parsed as a TOML value (number,
/// bool, array, inline table, quoted string) and else taken as a bare string.
pub fn apply_set(root: &mut toml::Table, assignment: &str) -> Result<()> {
    let mut whole = toml::Value::Table(std::mem::take(root));
    let result = set_in(&mut whole, assignment);
    if let toml::Value::Table(t) = whole {
        *root = t;
    }
    result
}

fn set_in(root: &mut toml::Value, assignment: &str) -> Result<()> {
    let Some((key, raw)) = assignment.split_once('=') else {
        bail!("expected KEY=VALUE, e.g. --set cap.height_mm=0.3");
    };
    let key = key.trim();
    let value = parse_toml_value(raw.trim());
    let parts: Vec<&str> = key.split('.').collect();
    if parts.iter().any(|p| p.is_empty()) {
        bail!("`{key}` is not a dotted key path");
    }
    let mut cur = root;
    for (i, part) in parts.iter().enumerate() {
        let last = i + 1 == parts.len();
        let here = parts[..i].join(".");
        cur = match cur {
            toml::Value::Table(t) => {
                if last {
                    t.insert(part.to_string(), value);
                    return Ok(());
                }
                t.entry(part.to_string())
                    .or_insert_with(|| toml::Value::Table(toml::Table::new()))
            }
            toml::Value::Array(a) => {
                let idx: usize = part
                    .parse()
                    .map_err(|_| anyhow::anyhow!("`{here}` is an array: index it by number"))?;
                let len = a.len();
                let slot = a.get_mut(idx).ok_or_else(|| {
                    anyhow::anyhow!("`{here}` has {len} elements, index {idx} is out of range")
                })?;
                if last {
                    *slot = value;
                    return Ok(());
                }
                slot
            }
            _ => bail!("`{here}` is not a table, cannot set `{key}`"),
        };
    }
    Ok(())
}

fn parse_toml_value(raw: &str) -> toml::Value {
    let doc = format!("v = {raw}");
    match toml::from_str::<toml::Table>(&doc) {
        Ok(mut t) => t
            .remove("v")
            .unwrap_or_else(|| toml::Value::String(raw.to_string())),
        Err(_) => toml::Value::String(raw.to_string()),
    }
}

/// Sets `volume_fraction` of the first `kind = "particles"` component.
pub fn set_concentration(root: &mut toml::Table, f: f64) -> Result<()> {
    medium::component::check_volume_fraction(f)
        .map_err(|e| anyhow::anyhow!("a volume fraction {e}"))?;
    let comps = root
        .get_mut("cap")
        .and_then(|c| c.as_table_mut())
        .and_then(|c| c.get_mut("components"))
        .and_then(|c| c.as_array_mut())
        .ok_or_else(|| anyhow::anyhow!("the scene has no [[cap.components]]: nothing to set"))?;
    for c in comps.iter_mut() {
        if let Some(t) = c.as_table_mut() {
            if t.get("kind").and_then(|k| k.as_str()) == Some("particles") {
                t.insert("volume_fraction".into(), toml::Value::Float(f));
                return Ok(());
            }
        }
    }
    bail!("the scene has no component with kind = \"particles\" for --concentration")
}
