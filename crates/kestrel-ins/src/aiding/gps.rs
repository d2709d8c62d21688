//! GPS altitude: `q = h`, white noise, no bias or scale-factor state by default, so
//! `H = [1, 0]` (the paper's eq. 5 and 8).

use super::{AidingSensor, Kinematics, SensorCommon};
use crate::sensors::Gps;

/// A GPS altitude receiver.
#[derive(Debug, Clone, PartialEq)]
pub struct GpsSensor {
    /// Name, rate and error model.
    pub common: SensorCommon,
}

impl GpsSensor {
    /// The sensor of a [`Gps`]'s parameters at `rate_hz`, first fix at `first` s.
    pub fn from_paper(name: impl Into<String>, g: &Gps, rate_hz: f64, first: f64) -> Self {
        Self {
            common: SensorCommon {
                first,
                ..SensorCommon::white(name, rate_hz, g.noise_sigma)
            },
        }
    }
}

impl AidingSensor for GpsSensor {
    fn common(&self) -> &SensorCommon {
        &self.common
    }
    fn kind(&self) -> &'static str {
        "gps"
    }
    fn quantity(&self, at: &Kinematics) -> f64 {
        at.h
    }
    fn jacobian(&self, _: &Kinematics) -> [f64; 2] {
        [1.0, 0.0]
    }
    fn noiseless(&self) -> Box<dyn AidingSensor> {
        Box::new(Self {
            common: self.common.noiseless(),
        })
    }
}
