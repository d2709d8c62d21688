//! Observability and consistency analysis against analytic cases.

mod consistency;
mod convert;
mod observability;
mod system;
