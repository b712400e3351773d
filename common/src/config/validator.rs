//! Collecting field errors during validation.

use super::{ConfigError, FieldError, Range};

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

    /// Checks `x` against `range`, recording the error; true if it is inside.
    pub(crate) fn range(&mut self, field: &str, x: f64, range: &Range) -> bool {
        match range.check(field, x) {
            Ok(()) => true,
            Err(e) => {
                self.0.push(e);
                false
            }
        }
    }

    pub(crate) fn finite(&mut self, field: &str, x: f64) -> bool {
        self.range(field, x, &Range::FINITE)
    }

    pub(crate) fn positive(&mut self, field: &str, x: f64) -> bool {
        self.range(field, x, &Range::POSITIVE)
    }

    pub(crate) fn finish(self) -> Result<(), ConfigError> {
        if self.0.is_empty() {
            Ok(())
        } else {
            Err(ConfigError::Invalid(self.0))
        }
    }
}
