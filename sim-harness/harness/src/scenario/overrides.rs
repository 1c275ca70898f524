//! `--set KEY=VALUE`: one override of a scenario's TOML before it is read.

use super::ScenarioLoadError;

/// Sets `a.b.c=VALUE` in `table`. Setting one form of a placement (`robots.random`)
/// drops the others (`grid`, `positions`), which would conflict.
pub(super) fn apply_override(table: &mut toml::Table, text: &str) -> Result<(), ScenarioLoadError> {
    let bad = |problem: &str| ScenarioLoadError::Override { text: text.to_string(), problem: problem.to_string() };
    let (key, value) = text.split_once('=').ok_or_else(|| bad("expected KEY=VALUE"))?;
    let path: Vec<&str> = key.trim().split('.').map(str::trim).collect();
    if path.iter().any(|k| k.is_empty()) {
        return Err(bad("empty key"));
    }
    let value: toml::Value = match toml::from_str::<toml::Table>(&format!("v = {}", value.trim())) {
        Ok(mut t) => t.remove("v").ok_or_else(|| bad("no value"))?,
        Err(_) => toml::Value::String(value.trim().to_string()),
    };
    let (last, parents) = path.split_last().ok_or_else(|| bad("empty key"))?;
    let mut here = table;
    for k in parents {
        let entry = here.entry((*k).to_string()).or_insert_with(|| toml::Value::Table(toml::Table::new()));
        here = entry.as_table_mut().ok_or_else(|| bad(&format!("`{k}` is not a table")))?;
    }
    if matches!(parents, ["robots"] | ["sensors"]) && ["grid", "positions", "random"].contains(last) {
        for other in ["grid", "positions", "random"] {
            here.remove(other);
        }
    }
    here.insert((*last).to_string(), value);
    Ok(())
}
