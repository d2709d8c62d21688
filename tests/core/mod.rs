//! Discretisation and kernel properties.

mod discretisation;
