//! Record specs: `all`, `AREA`, `AREA.STAGE`.

use super::*;

/// One item of a record spec.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub struct RecordItem {
    pub area: usize,
    pub stage: Stage,
}

/// Parses a record spec (`all`, `AREA`, `AREA.STAGE`, comma-separated) into
/// sorted, de-duplicated items. `path` names where the spec came from.
pub fn parse_record_spec(
    model: &Model,
    spec: &str,
    path: &str,
) -> Result<Vec<RecordItem>, ModelError> {
    let mut items = Vec::new();
    for part in spec.split(',').map(str::trim).filter(|p| !p.is_empty()) {
        if part == "all" {
            for area in 0..model.areas.len() {
                items.extend(Stage::ALL.iter().map(|&stage| RecordItem { area, stage }));
            }
            continue;
        }
        let (name, stage) = match part.split_once('.') {
            Some((a, s)) => (a, Some(s)),
            None => (part, None),
        };
        let area = area_ref(model, path, name)?;
        match stage {
            None => items.extend(Stage::ALL.iter().map(|&stage| RecordItem { area, stage })),
            Some(s) => {
                let stage: Stage = s.parse().map_err(|m: String| ModelError::new(path, m))?;
                items.push(RecordItem { area, stage });
            }
        }
    }
    items.sort();
    items.dedup();
    Ok(items)
}
