//! What a simulated trajectory produces: its epochs, its true height and the Monte Carlo
//! [`Summary`]. [`crate::reproduce::simulate`] makes them, [`crate::report`] reads them.

use kestrel_sim::Summary;

/// The results of one trajectory.
#[derive(Debug, Clone)]
pub struct TrajectoryResult {
    /// Trajectory name.
    pub name: String,
    /// Epoch times, s.
    pub times: Vec<f64>,
    /// True height at the epochs, m.
    pub height: Vec<f64>,
    /// Monte Carlo summary.
    pub summary: Summary,
}
