//! Random maneuvers for robustness campaigns, deterministic by seed, and the comparison of
//! planner settings on them that chose the default number of starts.
use attitude::slew::{solve, Maneuver, SlewSettings};
use attitude::{AttitudeError, RigidBody, TorqueBounds};

/// A small linear congruential generator: uniform numbers in `[0, 1)`.
struct Lcg(u64);

impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// A random slew of seed `seed`: a uniform axis, an angle of 30-180 deg from the identity,
/// principal moments of inertia in `[0.5, 3]`, unit torque bounds. With probability
/// `track_fraction` it is track-to-track, with body rates in `[-0.05, 0.05]` rad/s per axis
/// at both ends, otherwise rest-to-rest (the rest-to-rest maneuvers of a seed do not depend
/// on `track_fraction` being 0 or not).
pub fn random_maneuver(seed: u64, track_fraction: f64) -> Result<Maneuver, AttitudeError> {
    let mut rng = Lcg(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1);
    let mut r = || rng.next();
    let axis = {
        let (z, phi) = (2.0 * r() - 1.0, 2.0 * std::f64::consts::PI * r());
        let rho = (1.0 - z * z).sqrt();
        [rho * phi.cos(), rho * phi.sin(), z]
    };
    let angle = (30.0 + 150.0 * r()).to_radians();
    let inertia = [0.5 + 2.5 * r(), 0.5 + 2.5 * r(), 0.5 + 2.5 * r()];
    let mut rates = [[0.0; 3]; 2];
    if r() < track_fraction {
        for w in &mut rates {
            *w = [0.1 * (r() - 0.5), 0.1 * (r() - 0.5), 0.1 * (r() - 0.5)];
        }
    }
    let h = angle / 2.0;
    let s = h.sin();
    Maneuver::new(
        RigidBody::principal(inertia)?,
        TorqueBounds::symmetric([1.0; 3])?,
        [0.0, 0.0, 0.0, 1.0],
        [axis[0] * s, axis[1] * s, axis[2] * s, h.cos()],
        rates[0],
        rates[1],
    )
}

/// How often each settings variant misses the best branch, over a set of maneuvers.
#[derive(Debug, Clone, PartialEq)]
pub struct SettingsStudy {
    /// Maneuvers solved.
    pub maneuvers: usize,
    /// Per variant: maneuvers whose `t_f` is more than `1e-4` relative above the best of all
    /// variants (a failed or unconverged solve counts as a miss).
    pub misses: Vec<usize>,
    /// Per variant: the largest relative excess over the best.
    pub worst: Vec<f64>,
}

/// Solve every maneuver with each of the planner settings `variants` and compare each
/// result with the best of all variants.
pub fn compare_settings(maneuvers: &[Maneuver], variants: &[SlewSettings]) -> SettingsStudy {
    let mut misses = vec![0; variants.len()];
    let mut worst = vec![0.0f64; variants.len()];
    for m in maneuvers {
        let tfs: Vec<f64> = variants
            .iter()
            .map(|s| match solve(m, s) {
                Ok(r) if r.status.is_converged() => r.tf,
                _ => f64::INFINITY,
            })
            .collect();
        let best = tfs.iter().copied().fold(f64::INFINITY, f64::min);
        for (k, tf) in tfs.iter().enumerate() {
            let excess = (tf - best) / best;
            if excess.is_nan() || excess > 1e-4 {
                misses[k] += 1;
            }
            worst[k] = worst[k].max(if excess.is_nan() {
                f64::INFINITY
            } else {
                excess
            });
        }
    }
    SettingsStudy {
        maneuvers: maneuvers.len(),
        misses,
        worst,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rest_to_rest_maneuvers_do_not_depend_on_the_track_fraction() {
        for seed in 0..20 {
            let a = random_maneuver(seed, 0.0).unwrap();
            let b = random_maneuver(seed, 0.5).unwrap();
            if b.rest_to_rest() {
                assert_eq!(a, b);
            } else {
                assert_eq!((a.q0, a.qf), (b.q0, b.qf));
            }
        }
        let tracks = (0..100)
            .filter(|&s| !random_maneuver(s, 0.3).unwrap().rest_to_rest())
            .count();
        assert!((15..=45).contains(&tracks), "{tracks}");
    }

    #[test]
    fn a_study_counts_the_misses_against_the_best_variant() {
        let m: Vec<_> = (0..2).map(|s| random_maneuver(s, 0.0).unwrap()).collect();
        let with = |starts| SlewSettings {
            points: 25,
            starts,
            feasibility: attitude::slew::Feasibility::Points,
            ..SlewSettings::default()
        };
        let st = compare_settings(&m, &[with(1), with(4)]);
        assert_eq!(st.maneuvers, 2);
        // on each maneuver at least one variant is the best
        assert!(st.misses.iter().sum::<usize>() <= 2, "{st:?}");
        assert!(st.worst.iter().all(|w| *w >= 0.0));
        // the planner is deterministic: a variant never misses against itself
        let same = compare_settings(&m, &[with(4), with(4)]);
        assert_eq!((same.misses, same.worst), (vec![0, 0], vec![0.0, 0.0]));
    }
}
