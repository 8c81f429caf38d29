//! The air: steady wind, Dryden turbulence (MIL-F-8785C, low altitude) and
//! discrete 1 - cos gusts. The wind acts on the plant through the
//! translational drag of Eq. 17 (drag on the velocity relative to the air).

use crate::config::WindConfig;
use rand::RngExt;
use rand_distr::StandardNormal;
use rand_pcg::Pcg64Mcg;

/// Shortest turbulence length scale, and the lowest speed used to turn it
/// into a time constant (Dryden's form needs forward speed; a hovering
/// vehicle sees the gusts blown past it) [m], [m/s].
const MIN_SCALE_M: f64 = 3.0;
const MIN_SPEED_M_S: f64 = 3.0;
/// A gust rises and falls over this long [s].
const GUST_S: f64 = 2.0;

#[derive(Debug, Clone)]
pub struct Environment {
    cfg: WindConfig,
    /// steady wind, world frame (x north, y west, z up) [m/s]
    steady: [f64; 3],
    turbulence: [f64; 3],
    gust: Option<Gust>,
}

#[derive(Debug, Clone, Copy)]
struct Gust {
    dir: [f64; 2],
    t: f64,
}

impl Environment {
    pub fn new(cfg: &WindConfig) -> Environment {
        // meteorological: the wind blows *from* direction_deg (0 north, 90 east)
        let d = cfg.direction_deg.to_radians();
        let (n, e) = (-cfg.speed_m_s * d.cos(), -cfg.speed_m_s * d.sin());
        Environment {
            cfg: cfg.clone(),
            steady: [n, -e, 0.0],
            turbulence: [0.0; 3],
            gust: None,
        }
    }

    /// Still air: nothing to step.
    pub fn is_calm(&self) -> bool {
        self.cfg.speed_m_s == 0.0 && self.cfg.turbulence_m_s == 0.0 && self.cfg.gust_m_s == 0.0
    }

    /// Sets the steady wind (SIM_WIND_SPD, SIM_WIND_DIR).
    pub fn set_steady(&mut self, speed: f64, from_deg: f64) {
        self.cfg.speed_m_s = speed;
        self.cfg.direction_deg = from_deg;
        let d = from_deg.to_radians();
        let (n, e) = (-speed * d.cos(), -speed * d.sin());
        self.steady = [n, -e, 0.0];
    }

    pub fn set_turbulence(&mut self, sigma: f64) {
        self.cfg.turbulence_m_s = sigma;
    }

    pub fn config(&self) -> &WindConfig {
        &self.cfg
    }

    /// The wind now at height `h` [m] for a vehicle moving at `speed` [m/s]
    /// relative to the air, advanced by `dt` [s].
    pub fn step(&mut self, h: f64, speed: f64, dt: f64, rng: &mut Pcg64Mcg) -> [f64; 3] {
        let sigma_w = self.cfg.turbulence_m_s;
        if sigma_w > 0.0 {
            // MIL-F-8785C low-altitude scales, h in feet (at least 10 ft)
            let h_ft = (h.max(0.0) / 0.3048).max(10.0);
            let k = 0.177 + 0.000823 * h_ft;
            let sigma_uv = sigma_w / k.powf(0.4);
            let l_w = (h_ft * 0.3048).max(MIN_SCALE_M);
            let l_uv = (h_ft / k.powf(1.2) * 0.3048).max(MIN_SCALE_M);
            let v = speed.max(MIN_SPEED_M_S);
            for (i, (sigma, l)) in [(sigma_uv, l_uv), (sigma_uv, l_uv), (sigma_w, l_w)]
                .into_iter()
                .enumerate()
            {
                // first-order Gauss-Markov with the Dryden time constant L / V
                let a = (-v * dt / l).exp();
                let n: f64 = rng.sample(StandardNormal);
                self.turbulence[i] = a * self.turbulence[i] + sigma * (1.0 - a * a).sqrt() * n;
            }
        } else {
            self.turbulence = [0.0; 3];
        }
        let mut gust = [0.0; 3];
        if self.cfg.gust_m_s > 0.0 && self.cfg.gust_period_s > 0.0 {
            match self.gust.as_mut() {
                Some(g) => {
                    g.t += dt;
                    let s = 0.5 * (1.0 - (std::f64::consts::TAU * g.t / GUST_S).cos());
                    gust = [
                        self.cfg.gust_m_s * s * g.dir[0],
                        self.cfg.gust_m_s * s * g.dir[1],
                        0.0,
                    ];
                    if g.t >= GUST_S {
                        self.gust = None;
                    }
                }
                None => {
                    let u: f64 = rng.random();
                    if u < dt / self.cfg.gust_period_s {
                        let a: f64 = rng.random::<f64>() * std::f64::consts::TAU;
                        self.gust = Some(Gust {
                            dir: [a.cos(), a.sin()],
                            t: 0.0,
                        });
                    }
                }
            }
        }
        [
            self.steady[0] + self.turbulence[0] + gust[0],
            self.steady[1] + self.turbulence[1] + gust[1],
            self.steady[2] + self.turbulence[2] + gust[2],
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn cfg(speed: f64, dir: f64, turb: f64) -> WindConfig {
        WindConfig {
            speed_m_s: speed,
            direction_deg: dir,
            turbulence_m_s: turb,
            gust_m_s: 0.0,
            gust_period_s: 0.0,
        }
    }

    #[test]
    fn a_north_wind_blows_south() {
        let mut rng = Pcg64Mcg::seed_from_u64(1);
        let mut e = Environment::new(&cfg(5.0, 0.0, 0.0));
        let w = e.step(10.0, 0.0, 0.001, &mut rng);
        assert!((w[0] + 5.0).abs() < 1e-12 && w[1].abs() < 1e-12);
        // from the east: blows west (+y here)
        let mut e = Environment::new(&cfg(5.0, 90.0, 0.0));
        let w = e.step(10.0, 0.0, 0.001, &mut rng);
        assert!((w[1] - 5.0).abs() < 1e-9 && w[0].abs() < 1e-9);
    }

    #[test]
    fn turbulence_has_the_asked_spread_vertically() {
        let mut rng = Pcg64Mcg::seed_from_u64(7);
        let mut e = Environment::new(&cfg(0.0, 0.0, 1.0));
        let n = 400_000;
        let (mut s, mut s2) = (0.0, 0.0);
        for _ in 0..n {
            let w = e.step(20.0, 5.0, 0.01, &mut rng);
            s += w[2];
            s2 += w[2] * w[2];
        }
        let mean = s / n as f64;
        let sd = (s2 / n as f64 - mean * mean).sqrt();
        assert!((sd - 1.0).abs() < 0.1, "vertical sigma {sd:.3}");
        assert!(mean.abs() < 0.1, "mean {mean:.3}");
    }
}
