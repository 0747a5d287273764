//! How the configuration refuses a file: [`ConfigFileError`], one sentence naming the
//! file, the field and the value, and the helpers every section uses to say so in the
//! same words (a bound stated with the value, a TOML error with its line and key).

/// Why a configuration file (daemon config, machine file or the model it names) was
/// refused: one sentence naming the file, the field and the value; the underlying error
/// (IO, machine config, model file) is the [`source`](std::error::Error::source).
#[derive(Debug, thiserror::Error)]
pub enum ConfigFileError {
    /// A field or value of the daemon config is wrong (the sentence says which).
    #[error("{0}")]
    Invalid(String),
    /// A machine's probe or oil bearing is not in its rotor model.
    #[error("machine {machine:?}: field `{field}` {detail}")]
    NotInModel {
        /// The machine.
        machine: String,
        /// The field, e.g. `probes[2].bearing`.
        field: String,
        /// What is wrong, naming the model file and what it has.
        detail: String,
    },
    /// A file cannot be read.
    #[error("cannot read {what} {path}: {source}.")]
    Read {
        /// What the file is (`config`, `machine config`).
        what: &'static str,
        /// The file, as named in messages.
        path: String,
        /// The IO error.
        source: std::io::Error,
    },
    /// A file the config lists cannot be read.
    #[error("{origin}: machines[{index}].file {path}: {source}.")]
    MachineFile {
        /// The daemon config.
        origin: String,
        /// Index in `machines`.
        index: usize,
        /// The machine file.
        path: String,
        /// The IO error.
        source: std::io::Error,
    },
    /// A machine config is invalid.
    #[error(transparent)]
    Machine(#[from] crate::monitor::config::ConfigError),
    /// The rotor model a machine names is invalid or unreadable.
    #[error("machine {machine:?}: {source}")]
    Model {
        /// Machine id.
        machine: String,
        /// What is wrong with the model file.
        source: crate::model::ModelError,
    },
    /// The model cannot predict for the machine's hot-spot candidates.
    #[error("machine {machine:?}, model {model}: {source}.")]
    Predictor {
        /// Machine id.
        machine: String,
        /// The model file, as named in messages.
        model: String,
        /// What is wrong (unknown hot spot, no hot spots).
        source: crate::solve::predictor::PredictorError,
    },
}

/// A number of seconds (or other unit) within `[lo, hi]`; the error states the bound.
pub(super) fn within(
    origin: &str,
    field: &str,
    v: f64,
    (lo, hi): (f64, f64),
    unit: &str,
) -> Result<(), ConfigFileError> {
    if v.is_finite() && v >= lo && v <= hi {
        Ok(())
    } else {
        Err(ConfigFileError::Invalid(format!(
            "{origin}: field `{field}` must be between {lo} and {hi} {unit}, got {v}."
        )))
    }
}

/// A count within `[lo, hi]`; the error states the bound.
pub(super) fn within_int(
    origin: &str,
    field: &str,
    v: u64,
    (lo, hi): (u64, u64),
) -> Result<(), ConfigFileError> {
    if (lo..=hi).contains(&v) {
        Ok(())
    } else {
        Err(ConfigFileError::Invalid(format!(
            "{origin}: field `{field}` must be between {lo} and {hi}, got {v}."
        )))
    }
}

/// One sentence for a TOML error: file, line, the key on that line, what is wrong.
pub(super) fn toml_error(origin: &str, text: &str, e: &toml::de::Error) -> ConfigFileError {
    let msg = e.message().trim().replace('\n', " ");
    let Some(span) = e.span() else {
        return ConfigFileError::Invalid(format!("{origin}: {msg}."));
    };
    let start = span.start.min(text.len());
    let line_no = text[..start].matches('\n').count() + 1;
    let line = text.lines().nth(line_no - 1).unwrap_or("");
    let key = line
        .split_once('=')
        .map(|(k, _)| k.trim())
        .filter(|k| !k.is_empty() && !k.starts_with('['));
    match key {
        Some(k) => {
            ConfigFileError::Invalid(format!("{origin}, line {line_no}: field `{k}`: {msg}."))
        }
        None => ConfigFileError::Invalid(format!("{origin}, line {line_no}: {msg}.")),
    }
}
