//! Trace and summary records.
