//! A barometric altimeter: `q = h`, so `H = [1, 0 | -1, -h]` (the paper's eq. 2 and 4).
//!
//! The paper's barometer ([`crate::sensors::Barometer`]) is [`BaroSensor::from_paper`]: a
//! Gauss–Markov bias and a scale-factor state. A second barometer is another instance with
//! its own noise, bias time constant and scale factor.

use super::{AidingSensor, Bias, Kinematics, SensorCommon};
use crate::sensors::Barometer;

/// A barometric altimeter.
#[derive(Debug, Clone, PartialEq)]
pub struct BaroSensor {
    /// Name, rate and error model.
    pub common: SensorCommon,
}

impl BaroSensor {
    /// The sensor of a [`Barometer`]'s parameters at `rate_hz`: a Gauss–Markov bias with its
    /// `τ`, driving and initial sigmas, and a scale-factor state.
    pub fn from_paper(name: impl Into<String>, b: &Barometer, rate_hz: f64) -> Self {
        Self {
            common: SensorCommon {
                bias: Bias::GaussMarkov {
                    tau: b.bias_tau,
                    driving_sigma: b.bias_driving_sigma,
                    initial_sigma: b.bias_initial_sigma,
                },
                scale_sigma: Some(b.scale_sigma),
                ..SensorCommon::white(name, rate_hz, b.noise_sigma)
            },
        }
    }
}

impl AidingSensor for BaroSensor {
    fn common(&self) -> &SensorCommon {
        &self.common
    }
    fn kind(&self) -> &'static str {
        "baro"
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
