//! Scenario configuration (filled in below).
