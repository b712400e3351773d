//! Collecting field errors during validation.

use super::{ConfigError, FieldError};

/// Collects field errors.
#[derive(Default)]
pub(crate) struct Validator(pub(crate) Vec<FieldError>);

impl Validator {
    pub(crate) fn err(&mut self, field: impl Into<String>, message: impl Into<String>) {
        self.0.push(FieldError {
            field: field.into(),
            message: message.into(),
        });
    }

    pub(crate) fn finite(&mut self, field: &str, x: f64) -> bool {
        if x.is_finite() {
            true
        } else {
            self.err(field, format!("must be finite, got {x}"));
            false
        }
    }

    pub(crate) fn positive(&mut self, field: &str, x: f64) -> bool {
        if x.is_finite() && x > 0.0 {
            true
        } else {
            self.err(field, format!("must be finite and > 0, got {x}"));
            false
        }
    }

    pub(crate) fn finish(self) -> Result<(), ConfigError> {
        if self.0.is_empty() {
            Ok(())
        } else {
            Err(ConfigError::Invalid(self.0))
        }
    }
}
