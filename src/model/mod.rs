//! Model files: serde types with their defaults, parsing with JSON-path
//! errors, and semantic validation.

mod json;
mod path;
pub use path::{path_segments, resolved_segments, set_json_path};
mod types;
mod validate;

pub(crate) use json::special_kind;
pub use json::MAX_MODEL_BYTES;
pub use types::*;
pub use validate::{parse_record_spec, RecordItem};

use thiserror::Error;

/// The built-in Neurobot II model (`assets/neurobot2.json`).
pub const NEUROBOT2_JSON: &str = include_str!("../../assets/neurobot2.json");

/// A fault in a model file, with the JSON path of the fault.
#[derive(Debug, Error, Clone, PartialEq)]
#[error("{path}: {message}")]
pub struct ModelError {
    pub path: String,
    pub message: String,
}

impl ModelError {
    pub fn new(path: impl Into<String>, message: impl Into<String>) -> Self {
        ModelError {
            path: path.into(),
            message: message.into(),
        }
    }

    /// The same fault in a model found under key `prefix` of a larger
    /// document (a run manifest's `model`).
    pub fn under(mut self, prefix: &str) -> Self {
        self.path = match self.path.as_str() {
            "." => prefix.to_string(),
            p if p.starts_with('(') => return self,
            p if p.starts_with('[') => format!("{prefix}{p}"),
            p => format!("{prefix}.{p}"),
        };
        self
    }
}

/// What a top-level key says a JSON document is, when it is not a model.
enum Document<'a> {
    /// A model file.
    Model,
    /// A run manifest (`DIR/manifest.json`, it has `nsp_version`): its
    /// `model` is the resolved model of the run.
    Manifest(&'a serde_json::Value),
    /// A checkpoint's `checkpoint.json`.
    Checkpoint,
}

fn document(value: &serde_json::Value) -> Result<Document<'_>, ModelError> {
    let Some(obj) = value.as_object() else {
        return Ok(Document::Model);
    };
    if obj.contains_key("nsp_version") {
        return match obj.get("model") {
            Some(m) => Ok(Document::Manifest(m)),
            None => Err(ModelError::new(
                "model",
                "a run manifest (it has \"nsp_version\") needs the run's \"model\"",
            )),
        };
    }
    if obj.get("format").and_then(|f| f.as_str()) == Some("nsp-checkpoint") {
        return Ok(Document::Checkpoint);
    }
    Ok(Document::Model)
}

impl Model {
    /// Parses and validates a model from JSON text.
    pub fn from_json(text: &str) -> Result<Model, ModelError> {
        Model::from_value(json::parse(text)?)
    }

    /// Parses and validates a model from a JSON value.
    pub fn from_value(value: serde_json::Value) -> Result<Model, ModelError> {
        validate::check_numbers(&value, &mut String::new())?;
        let model: Model = serde_path_to_error::deserialize(&value).map_err(|e| {
            let path = e.path().to_string();
            let inner = e.inner().to_string();
            let path = json::refine_tagged(&value, e.path(), &path, &inner).unwrap_or(path);
            let message = validate::explain_serde(&inner);
            ModelError::new(if path.is_empty() { ".".into() } else { path }, message)
        })?;
        validate::validate(&model)?;
        Ok(model)
    }

    /// Parses and validates a model file's text, or a run manifest's
    /// (`DIR/manifest.json`), whose `model` is the run's resolved model.
    pub fn from_document(text: &str) -> Result<Model, ModelError> {
        let value = json::parse(text)?;
        match document(&value)? {
            Document::Model => Model::from_value(value),
            Document::Manifest(m) => Model::from_value(m.clone()).map_err(|e| e.under("model")),
            Document::Checkpoint => Err(ModelError::new(
                "format",
                "this is a checkpoint, not a model file; continue it with `nsp resume DIR`",
            )),
        }
    }

    /// Reads a model file or a run manifest (see [`Model::from_document`]);
    /// `None` gives the built-in Neurobot II.
    pub fn load(path: Option<&std::path::Path>) -> Result<Model, ModelError> {
        match path {
            None => Model::from_json(NEUROBOT2_JSON),
            Some(p) => Model::from_document(&json::read(p)?),
        }
    }

    /// The model with every default filled in (per-area neuron parameters
    /// made explicit), as written to `manifest.json`.
    pub fn resolved(&self) -> Model {
        let mut m = self.clone();
        for a in &mut m.areas {
            a.neuron = NeuronOverrides::full(&a.neuron.apply(&self.neuron));
        }
        m.neuron.refractory_gain = Some(self.neuron.refractory_gain());
        m
    }

    pub fn area_index(&self, name: &str) -> Option<usize> {
        self.areas.iter().position(|a| a.name == name)
    }

    /// Every link class as `LINK.CLASS`, in the order growth makes the
    /// network's classes (links in order, each link's classes in order).
    pub fn class_names(&self) -> Vec<String> {
        self.links
            .iter()
            .flat_map(|l| {
                l.classes
                    .iter()
                    .map(move |c| format!("{}.{}", l.name, c.name))
            })
            .collect()
    }

    /// The network class index of `LINK.CLASS`.
    pub fn class_index(&self, name: &str) -> Option<usize> {
        self.class_names().iter().position(|n| n == name)
    }
}
