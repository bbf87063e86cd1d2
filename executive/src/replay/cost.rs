//! What a flight cost, in the figures a control engineer judges timing by: the tracking error's
//! RMSE (whole run and t ≥ `steady_from_s`), its maximum and its integral of squares, per axis and
//! in 3D, and the control effort (the rotors' total speed variation). A sink: it sees every state
//! of the flight and allocates nothing.

use flight::sample::{FlightSink, Sample};
use serde::Serialize;

/// A figure per axis and in 3D.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Axes {
    pub x: f64,
    pub y: f64,
    pub z: f64,
    #[serde(rename = "3d")]
    pub norm: f64,
}

impl Axes {
    fn rms(sq: [f64; 3], n: u64) -> Self {
        let n = n as f64;
        let [x, y, z] = sq.map(|s| (s / n).sqrt());
        Self { x, y, z, norm: ((sq[0] + sq[1] + sq[2]) / n).sqrt() }
    }

    fn minus(&self, other: &Self) -> Self {
        Self { x: self.x - other.x, y: self.y - other.y, z: self.z - other.z, norm: self.norm - other.norm }
    }
}

/// A flight's cost (see the module header).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Cost {
    pub rmse_m: Axes,
    /// Over t ≥ `steady_from_s` (`null`: the run ended before).
    pub rmse_steady_m: Option<Axes>,
    pub max_err_m: Axes,
    /// ∫ e² dt over the whole run (m²·s).
    pub ise_m2s: Axes,
    /// Σ over ticks and rotors of |Δω| (rad/s).
    pub effort_rad_s: f64,
}

impl Cost {
    /// `self − other`, figure by figure.
    pub fn minus(&self, other: &Self) -> Self {
        Self {
            rmse_m: self.rmse_m.minus(&other.rmse_m),
            rmse_steady_m: self.rmse_steady_m.zip(other.rmse_steady_m).map(|(a, b)| a.minus(&b)),
            max_err_m: self.max_err_m.minus(&other.max_err_m),
            ise_m2s: self.ise_m2s.minus(&other.ise_m2s),
            effort_rad_s: self.effort_rad_s - other.effort_rad_s,
        }
    }
}

/// Sums of squares and maxima over a window of the flight.
#[derive(Debug, Clone, Copy, Default)]
struct Window {
    n: u64,
    sq: [f64; 3],
    max: [f64; 4],
}

impl Window {
    fn add(&mut self, e: [f64; 3]) {
        self.n += 1;
        for ((sq, max), e) in self.sq.iter_mut().zip(&mut self.max).zip(e) {
            *sq += e * e;
            *max = max.max(e.abs());
        }
        self.max[3] = self.max[3].max((e[0] * e[0] + e[1] * e[1] + e[2] * e[2]).sqrt());
    }
}

/// The sink that measures a [`Cost`].
#[derive(Debug, Clone)]
pub struct CostMeter {
    steady_from_s: f64,
    dt: f64,
    whole: Window,
    steady: Window,
    effort: f64,
    rotors: Option<[f64; 4]>,
}

impl CostMeter {
    pub fn new(steady_from_s: f64, dt: f64) -> Self {
        Self { steady_from_s, dt, whole: Window::default(), steady: Window::default(), effort: 0.0, rotors: None }
    }

    pub fn cost(&self) -> Cost {
        let w = &self.whole;
        let ise = w.sq.map(|s| s * self.dt);
        Cost {
            rmse_m: Axes::rms(w.sq, w.n),
            rmse_steady_m: (self.steady.n > 0).then(|| Axes::rms(self.steady.sq, self.steady.n)),
            max_err_m: Axes { x: w.max[0], y: w.max[1], z: w.max[2], norm: w.max[3] },
            ise_m2s: Axes { x: ise[0], y: ise[1], z: ise[2], norm: ise[0] + ise[1] + ise[2] },
            effort_rad_s: self.effort,
        }
    }
}

impl FlightSink for CostMeter {
    fn record(&mut self, sample: &Sample<'_>) {
        let e = sample.state.position - sample.reference.position;
        let e = [e.x, e.y, e.z];
        self.whole.add(e);
        if sample.t >= self.steady_from_s {
            self.steady.add(e);
        }
        let w = sample.state.rotor_speeds;
        let now = [w[0], w[1], w[2], w[3]];
        if let Some(before) = self.rotors.replace(now) {
            self.effort += now.iter().zip(before).map(|(a, b)| (a - b).abs()).sum::<f64>();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_figures_are_the_textbook_ones_on_a_known_error() {
        let state = plant::PlantState::hovering_at(plant::Vec3::zeros(), &plant::Airframe::default());
        let reference = controllers::RefSample { position: plant::Vec3::zeros(), velocity: plant::Vec3::zeros(), acceleration: plant::Vec3::zeros(), yaw: 0.0 };
        let mut meter = CostMeter::new(1.0, 0.5);
        for (t, x) in [(0.0, 3.0), (0.5, 4.0), (1.0, 0.0), (1.5, 2.0)] {
            let mut s = state;
            s.position.x = x;
            s.rotor_speeds[0] = 10.0 * x;
            meter.record(&Sample { tick: 0, t, state: &s, reference: &reference, control: None, sensors: None, estimate: None });
        }
        let c = meter.cost();
        assert_eq!(c.rmse_m.x, (29.0f64 / 4.0).sqrt());
        assert_eq!(c.rmse_steady_m.unwrap().x, 2.0f64.sqrt(), "t ≥ 1 s: 0 and 2");
        assert_eq!((c.max_err_m.x, c.max_err_m.norm), (4.0, 4.0));
        assert_eq!(c.ise_m2s.x, 29.0 * 0.5);
        assert_eq!(c.effort_rad_s, 10.0 + 40.0 + 20.0, "only rotor 1 changed: 30 → 40 → 0 → 20 rad/s");
        assert_eq!(c.rmse_m.norm, c.rmse_m.x, "y and z were on the reference");
    }
}
