//! `nsp inspect` and `nsp model dump`: what a model grows into, and the
//! model with every default filled in.

use super::{out, InputError};
use crate::InspectArgs;
use std::path::PathBuf;

/// Prints the resolved model as JSON.
pub fn model_dump(model: Option<PathBuf>) -> anyhow::Result<()> {
    let m = nsp::model::Model::load(model.as_deref()).map_err(|e| InputError(e.to_string()))?;
    out(&format!(
        "{}\n",
        serde_json::to_string_pretty(&m.resolved())?
    ))?;
    Ok(())
}

/// Prints a model's areas, classes, synapses and memory, as text or JSON.
pub fn inspect(a: InspectArgs) -> anyhow::Result<()> {
    let InspectArgs {
        model,
        seed,
        batch,
        json,
    } = a;
    let mut m = nsp::model::Model::load(model.as_deref()).map_err(|e| InputError(e.to_string()))?;
    if let Some(s) = seed {
        m.seed = s;
    }
    // Growth refuses some valid-looking models (too many candidates); that
    // is the model's fault, with its JSON path.
    nsp::resources::check_fits(&m, None).map_err(|e| InputError(e.to_string()))?;
    let net = nsp::growth::grow(&m).map_err(|e| InputError(e.to_string()))?;
    if json {
        let mut v = nsp::inspect::describe_json(&m, &net);
        if let Some(b) = batch {
            v["batch"] = nsp::inspect::batch_json(&net, b as usize);
        }
        out(&format!("{}\n", serde_json::to_string_pretty(&v)?))?;
    } else {
        out(&nsp::inspect::describe(&m, &net))?;
        if let Some(b) = batch {
            out(&nsp::inspect::describe_batch(&net, b as usize))?;
        }
    }
    Ok(())
}
