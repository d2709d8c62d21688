//! A vertical-velocity sensor (air data or Doppler): `q = v`, so `H = [0, 1 | -1, -v]`.

use super::{AidingSensor, Kinematics, SensorCommon};

/// A vertical-velocity sensor.
#[derive(Debug, Clone, PartialEq)]
pub struct VelocitySensor {
    /// Name, rate and error model.
    pub common: SensorCommon,
}

impl AidingSensor for VelocitySensor {
    fn common(&self) -> &SensorCommon {
        &self.common
    }
    fn kind(&self) -> &'static str {
        "vertical-velocity"
    }
    fn quantity(&self, at: &Kinematics) -> f64 {
        at.v
    }
    fn jacobian(&self, _: &Kinematics) -> [f64; 2] {
        [0.0, 1.0]
    }
    fn noiseless(&self) -> Box<dyn AidingSensor> {
        Box::new(Self {
            common: self.common.noiseless(),
        })
    }
}
