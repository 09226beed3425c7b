//! Robustness campaigns (`idvd campaign`): many random maneuvers, each planned and each checked by the project's
//! own forward integration, with a report of what converged-and-verified, what failed and
//! how, and how long the solves took.
//!
//! The maneuvers ([`campaign_maneuver`]): uniform random attitudes `q0` and `qf` (so every
//! angle up to 180 deg, most of them large), principal or full symmetric inertias whose
//! principal moments span a ratio of up to 10, asymmetric per-axis torque bounds, and in
//! 30 % of them boundary rates at both ends that the bounds can reach and hold.
use attitude::closed_loop::{simulate, ClosedLoopSettings, InertiaError};
use attitude::slew::{solve, Feasibility, Maneuver, SlewSettings};
use attitude::Quat;
use attitude::{AttitudeError, RigidBody, TorqueBounds};
use flatness_core::rng::SplitMix64;
use serde::Serialize;
use solvers::idvd::PlanSettings;
use std::collections::BTreeMap;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::Instant;
use translation::docking::{Docking, DockingMode, DockingSettings};
use translation::{Dynamics, KeepOut, Transfer, TransferError, TransferSettings};

/// Fraction of the maneuvers with boundary rates.
pub const TRACK_FRACTION: f64 = 0.3;

/// One random maneuver of a campaign.
#[derive(Debug, Clone, PartialEq)]
pub struct CampaignManeuver {
    /// The maneuver.
    pub maneuver: Maneuver,
    /// Whether the inertia is a full (non-diagonal) matrix.
    pub full_inertia: bool,
}

/// A uniform random unit quaternion (Shoemake, "Uniform random rotations", Graphics Gems
/// III, 1992).
fn random_quat(r: &mut SplitMix64) -> [f64; 4] {
    let (u1, u2, u3) = (r.uniform(), r.uniform(), r.uniform());
    let tau = std::f64::consts::TAU;
    let (a, b) = ((1.0 - u1).sqrt(), u1.sqrt());
    [
        a * (tau * u2).sin(),
        a * (tau * u2).cos(),
        b * (tau * u3).sin(),
        b * (tau * u3).cos(),
    ]
}

/// The rotation matrix of a unit quaternion (scalar last), body to reference.
fn rotation(q: [f64; 4]) -> [[f64; 3]; 3] {
    let [x, y, z, w] = q;
    [
        [
            1.0 - 2.0 * (y * y + z * z),
            2.0 * (x * y - z * w),
            2.0 * (x * z + y * w),
        ],
        [
            2.0 * (x * y + z * w),
            1.0 - 2.0 * (x * x + z * z),
            2.0 * (y * z - x * w),
        ],
        [
            2.0 * (x * z - y * w),
            2.0 * (y * z + x * w),
            1.0 - 2.0 * (x * x + y * y),
        ],
    ]
}

/// Maneuver `index` of the campaign of `seed` (the same on every machine).
///
/// Principal moments are log-uniform in `[1, 10]`; half the bodies are rotated by a
/// uniform random rotation (a full inertia matrix). Torque bounds are uniform in
/// `[0.5, 2]` per axis and side. Boundary rates (in [`TRACK_FRACTION`] of the maneuvers) are
/// uniform per axis within a quarter of the peak rate of a 180-deg bang-bang slew about that
/// axis, `sqrt(pi a_i)` with `a_i` the smaller bound over `I_ii`, redrawn (then halved)
/// until the gyroscopic torque `w x I w` needs at most half of every bound.
pub fn campaign_maneuver(seed: u64, index: u64) -> Result<CampaignManeuver, AttitudeError> {
    let mut r = SplitMix64::new(seed ^ index.wrapping_mul(0xD1B5_4A32_D192_ED03));
    // (decorrelate consecutive indices)
    r.next_u64();
    let q0 = random_quat(&mut r);
    let qf = random_quat(&mut r);
    let d: [f64; 3] = std::array::from_fn(|_| 10f64.powf(r.uniform()));
    let full_inertia = r.uniform() < 0.5;
    let inertia = if full_inertia {
        let rot = rotation(random_quat(&mut r));
        std::array::from_fn(|i| {
            std::array::from_fn(|j| (0..3).map(|k| rot[i][k] * d[k] * rot[j][k]).sum::<f64>())
        })
    } else {
        [[d[0], 0.0, 0.0], [0.0, d[1], 0.0], [0.0, 0.0, d[2]]]
    };
    // exactly symmetric
    let inertia: [[f64; 3]; 3] =
        std::array::from_fn(|i| std::array::from_fn(|j| 0.5 * (inertia[i][j] + inertia[j][i])));
    let body = RigidBody::new(inertia)?;
    let tmax: [f64; 3] = std::array::from_fn(|_| r.range(0.5, 2.0));
    let tmin: [f64; 3] = std::array::from_fn(|_| -r.range(0.5, 2.0));
    let bounds = TorqueBounds::new(tmin, tmax)?;
    let mut rates = [[0.0; 3]; 2];
    if r.uniform() < TRACK_FRACTION {
        let limit: [f64; 3] = std::array::from_fn(|i| {
            let a = tmax[i].min(-tmin[i]) / inertia[i][i];
            0.25 * (std::f64::consts::PI * a).sqrt()
        });
        for w in &mut rates {
            let mut scale = 1.0;
            for attempt in 0.. {
                *w = std::array::from_fn(|i| scale * limit[i] * r.symmetric());
                let g = body.torque(*w, [0.0; 3]);
                if (0..3).all(|i| g[i].abs() <= 0.5 * tmax[i].min(-tmin[i])) {
                    break;
                }
                if attempt >= 8 {
                    scale *= 0.5;
                }
            }
        }
    }
    let maneuver = Maneuver::new(body, bounds, q0, qf, rates[0], rates[1])?;
    Ok(CampaignManeuver {
        maneuver,
        full_inertia,
    })
}

/// A planner configuration of the campaign.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Config {
    /// Bezier order.
    pub order: usize,
    /// Evaluation points.
    pub points: usize,
    /// `points` or `continuous`.
    pub feasibility: Feasibility,
}

/// Options of `idvd campaign`.
#[derive(Debug, Clone)]
pub struct CampaignOptions {
    /// What is planned.
    pub model: CampaignModel,
    /// Maneuvers.
    pub count: usize,
    /// Seed of the maneuvers.
    pub seed: u64,
    /// Bezier orders, each solved for every maneuver.
    pub orders: Vec<usize>,
    /// Feasibility modes, each solved for every maneuver and order.
    pub feasibilities: Vec<Feasibility>,
    /// Evaluation points.
    pub points: usize,
    /// Maneuvers solved at a time (0: the machine's parallelism); each solve runs on one
    /// thread.
    pub threads: usize,
    /// Print a line per failure on stderr.
    pub verbose: bool,
    /// Print the progress on stderr (at most every 10 s).
    pub progress: bool,
}

/// The model a campaign plans.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum CampaignModel {
    /// Rigid-body slews ([`campaign_maneuver`]).
    Attitude,
    /// Point-mass transfers ([`campaign_transfer`]).
    Translation,
    /// Chasers docking with tumbling targets ([`campaign_docking`]).
    Docking,
    /// Slews flown in closed loop with model errors ([`campaign_simulation`]); a case
    /// verifies when it reaches its target within the settings' tolerances.
    Simulate,
}

/// Docking `index` of the campaign of `seed`: the literature case
/// ([`Docking::literature`]) with a circular orbit of radius uniform in 6700-42164 km
/// (LEO to GEO), chaser mass log-uniform in `[30, 300]` kg, force bounds in `[0.05, 0.5]` N
/// and torque bounds in `[0.3, 3]` N m per axis, a start 5-30 m away in a uniform
/// direction, uniform random attitudes of chaser and target, a target tumbling at a
/// log-uniform 0.1-6 deg/s about a uniform axis, principal moments of both in
/// `[300, 3000]` kg m^2 (redrawn until they obey the triangle inequality), full or port mode
/// half the time each, and the 2 m keep-out sphere in 70 % of them.
pub fn campaign_docking(seed: u64, index: u64) -> Result<Docking, TransferError> {
    let mut r = SplitMix64::new(seed ^ index.wrapping_mul(0x9E37_79B9_7F4A_7C15));
    r.next_u64();
    let lit = Docking::literature(DockingMode::Full {
        q_dock: Quat::new(0.0, 0.0, 1.0, 0.0),
    });
    let a = r.range(6700e3, 42164e3);
    // (redrawn until they obey the triangle inequality, as a rigid body's do)
    let moments = |r: &mut SplitMix64| -> [f64; 3] {
        loop {
            let m: [f64; 3] = std::array::from_fn(|_| r.range(300.0, 3000.0));
            if m.iter().all(|&x| x <= m.iter().sum::<f64>() - x) {
                return m;
            }
        }
    };
    let body =
        |m: [f64; 3]| RigidBody::principal(m).map_err(|e| TransferError::Invalid(e.to_string()));
    let chaser = body(moments(&mut r))?;
    let target = body(moments(&mut r))?;
    let quat = |r: &mut SplitMix64| {
        let q = random_quat(r);
        Quat::new(q[0], q[1], q[2], q[3])
    };
    let dist = r.range(5.0, 30.0);
    let r0 = random_direction(&mut r).map(|x| x * dist);
    let rate = 10f64
        .powf(r.range(0.1f64.log10(), 6.0f64.log10()))
        .to_radians();
    let target_w0 = random_direction(&mut r).map(|x| x * rate);
    let q_dock = lit.mode.q_dock();
    let d = Docking {
        mean_motion: (3.986e14 / (a * a * a)).sqrt(),
        mass: 10f64.powf(r.range(30f64.log10(), 300f64.log10())),
        chaser_body: chaser,
        force_max: std::array::from_fn(|_| r.range(0.05, 0.5)),
        torque_bounds: {
            let t: [f64; 3] = std::array::from_fn(|_| r.range(0.3, 3.0));
            TorqueBounds::symmetric(t).map_err(|e| TransferError::Invalid(e.to_string()))?
        },
        r0,
        q0: quat(&mut r),
        target_body: target,
        target_q0: quat(&mut r),
        target_w0,
        mode: if r.uniform() < 0.5 {
            DockingMode::Full { q_dock }
        } else {
            DockingMode::Port { q_dock }
        },
        keep_out_radius: (r.uniform() < 0.7).then_some(2.0),
        ..lit
    };
    d.validate()?;
    Ok(d)
}

/// Closed-loop case `index` of the campaign of `seed`: a slew of [`campaign_maneuver`]
/// flown with per-axis inertia errors uniform in `[-0.15, 0.15]`, a constant disturbance of
/// up to 3 % of the smallest torque bound in a uniform direction, attitude noise up to
/// 0.01 deg and rate noise up to 1e-4 rad/s, a plan margin uniform in `[0.85, 0.95]`, and
/// replanning every 0.25 s in 70 % of them (none in the others).
pub fn campaign_simulation(
    seed: u64,
    index: u64,
) -> Result<(Maneuver, ClosedLoopSettings), AttitudeError> {
    let m = campaign_maneuver(seed, index)?.maneuver;
    let mut r = SplitMix64::new(seed ^ index.wrapping_mul(0xC2B2_AE3D_27D4_EB4F));
    r.next_u64();
    let authority = (0..3)
        .map(|i| m.bounds.max[i].min(-m.bounds.min[i]))
        .fold(f64::INFINITY, f64::min);
    let dist = 0.03 * authority * r.uniform();
    let sim = ClosedLoopSettings {
        inertia_error: InertiaError::PerAxis(std::array::from_fn(|_| 0.15 * r.symmetric())),
        disturbance_torque: random_direction(&mut r).map(|x| x * dist),
        noise_attitude_deg: 0.01 * r.uniform(),
        noise_rate: 1e-4 * r.uniform(),
        seed: r.next_u64(),
        plan_margin: r.range(0.85, 0.95),
        replan_period: if r.uniform() < 0.7 { 0.25 } else { 0.0 },
        ..ClosedLoopSettings::default()
    };
    Ok((m, sim))
}

/// A uniform random direction.
fn random_direction(r: &mut SplitMix64) -> [f64; 3] {
    let (z, phi) = (r.symmetric(), std::f64::consts::TAU * r.uniform());
    let rho = (1.0 - z * z).sqrt();
    [rho * phi.cos(), rho * phi.sin(), z]
}

/// Transfer `index` of the campaign of `seed`: a double integrator or Clohessy-Wiltshire
/// motion (`n = 0.0011 rad/s`) half the time each; mass log-uniform in `[10, 1000]` kg,
/// per-axis force bounds uniform in `[0.05, 1]` N and in 20 % of the transfers a force-norm
/// bound between the largest per-axis bound and the norm of all three; start and end
/// positions at uniform directions and distances of 5-50 m from the origin; in 30 % of the
/// transfers end velocities up to a fifth of the speed a bang-bang transfer reaches; in
/// 30 % a keep-out sphere about a point near the middle of the straight line, of a radius
/// from a tenth to a quarter of the distance, shrunk until both ends are outside it.
pub fn campaign_transfer(seed: u64, index: u64) -> Result<Transfer, TransferError> {
    let mut r = SplitMix64::new(seed ^ index.wrapping_mul(0xA24B_AED4_963E_E407));
    r.next_u64();
    let mass = 10f64.powf(1.0 + 2.0 * r.uniform());
    let force_max: [f64; 3] = std::array::from_fn(|_| r.range(0.05, 1.0));
    let force_norm_max = (r.uniform() < 0.2).then(|| {
        let hi = force_max.iter().map(|f| f * f).sum::<f64>().sqrt();
        let lo = force_max.iter().copied().fold(0.0, f64::max);
        r.range(lo, hi)
    });
    let dynamics = if r.uniform() < 0.5 {
        Dynamics::DoubleIntegrator
    } else {
        Dynamics::ClohessyWiltshire {
            mean_motion: 0.0011,
        }
    };
    let point = |r: &mut SplitMix64| {
        let d = random_direction(r);
        let s = r.range(5.0, 50.0);
        d.map(|x| x * s)
    };
    let (r0, rf) = (point(&mut r), point(&mut r));
    let dist = ((0..3).map(|i| (rf[i] - r0[i]).powi(2)).sum::<f64>()).sqrt();
    let a = force_max.iter().copied().fold(f64::INFINITY, f64::min) / mass;
    let peak = (a * dist.max(1.0)).sqrt();
    let mut v = [[0.0; 3]; 2];
    if r.uniform() < 0.3 {
        for w in &mut v {
            let d = random_direction(&mut r);
            let s = 0.2 * peak * r.uniform();
            *w = d.map(|x| x * s);
        }
    }
    let keep_out = (r.uniform() < 0.3).then(|| {
        let mid: [f64; 3] = std::array::from_fn(|i| 0.5 * (r0[i] + rf[i]));
        let off = random_direction(&mut r).map(|x| x * 0.1 * dist);
        let center: [f64; 3] = std::array::from_fn(|i| mid[i] + off[i]);
        let to = |p: [f64; 3]| ((0..3).map(|i| (p[i] - center[i]).powi(2)).sum::<f64>()).sqrt();
        let radius = (r.range(0.1, 0.25) * dist).min(0.9 * to(r0).min(to(rf)));
        KeepOut { center, radius }
    });
    let t = Transfer {
        mass,
        force_max,
        force_norm_max,
        dynamics,
        r0,
        v0: v[0],
        rf,
        vf: v[1],
        keep_out,
    };
    t.validate()?;
    Ok(t)
}

/// Percentiles of the solve times, seconds.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Percentiles {
    /// Median.
    pub p50: f64,
    /// 90th percentile.
    pub p90: f64,
    /// 99th percentile.
    pub p99: f64,
    /// Largest.
    pub max: f64,
}

impl Percentiles {
    fn of(times: &[f64]) -> Self {
        let mut s = times.to_vec();
        s.sort_by(|a, b| a.total_cmp(b));
        let at = |q: f64| {
            if s.is_empty() {
                f64::NAN
            } else {
                s[((q * (s.len() - 1) as f64).round() as usize).min(s.len() - 1)]
            }
        };
        Self {
            p50: at(0.5),
            p90: at(0.9),
            p99: at(0.99),
            max: at(1.0),
        }
    }
}

/// One random case of a campaign.
enum Case {
    Slew(Box<Maneuver>),
    Transfer(Box<Transfer>),
    Docking(Box<Docking>),
    Simulation(Box<(Maneuver, ClosedLoopSettings)>),
}

/// The outcome of one case (a maneuver with one configuration).
#[derive(Debug, Clone, PartialEq)]
enum CaseOutcome {
    /// Converged, and the forward integration and the bound check agree.
    Verified,
    /// A typed failure: its kind (`MaxIterations`, `Unverified`, an error's name, ...).
    Failed(String, String),
    /// The planner panicked (a bug).
    Panic(String),
}

/// A case that did not verify.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FailedCase {
    /// Maneuver index.
    pub index: u64,
    /// Configuration.
    pub config: Config,
    /// Failure kind.
    pub kind: String,
    /// What was reported.
    pub message: String,
}

/// The results of one configuration.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ConfigReport {
    /// The configuration.
    pub config: Config,
    /// Cases run.
    pub count: usize,
    /// Converged and verified.
    pub verified: usize,
    /// Typed failures by kind.
    pub failures: BTreeMap<String, usize>,
    /// Panics.
    pub panics: usize,
    /// Solve-time percentiles (every case, failed ones included).
    pub solve_time_s: Percentiles,
}

/// The campaign report (`--json`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Report {
    /// What was planned.
    pub model: CampaignModel,
    /// Seed of the maneuvers.
    pub seed: u64,
    /// Maneuvers.
    pub maneuvers: usize,
    /// Cases: maneuvers times configurations.
    pub count: usize,
    /// Converged and verified cases.
    pub verified: usize,
    /// Fraction of the cases converged and verified.
    pub verified_fraction: f64,
    /// Typed failures by kind, all configurations.
    pub failures: BTreeMap<String, usize>,
    /// Cases whose solver converged but whose check failed (also under `failures` as
    /// `Unverified`): a wrong answer the planner would have reported as right.
    pub unverified: usize,
    /// Panics, all configurations.
    pub panics: usize,
    /// Solve-time percentiles over all cases.
    pub solve_time_s: Percentiles,
    /// Per configuration.
    pub configs: Vec<ConfigReport>,
    /// Every case that did not verify.
    pub failed_cases: Vec<FailedCase>,
    /// Wall-clock time of the campaign, seconds.
    pub wall_time_s: f64,
    /// Peak resident memory of the process over the campaign, MB (an upper bound on every
    /// case's; absent where the system does not report it).
    pub max_resident_mb: Option<f64>,
}

/// Most resident memory a campaign may reach, MB: more fails it (a case whose memory runs
/// away).
pub const MAX_RESIDENT_MB: f64 = 2048.0;

/// The process's peak resident memory, MB.
pub fn peak_resident_mb() -> Option<f64> {
    #[cfg(target_os = "linux")]
    {
        // SAFETY: getrusage writes into the zeroed struct it is given
        let mut u: libc::rusage = unsafe { std::mem::zeroed() };
        if unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut u) } == 0 {
            // (ru_maxrss is in KiB on Linux)
            return Some(u.ru_maxrss as f64 / 1024.0);
        }
    }
    None
}

/// The name of an error's variant, for the failure kinds.
fn error_kind(e: &AttitudeError) -> String {
    let d = format!("{e:?}");
    d.split(['(', ' ', '{'])
        .next()
        .unwrap_or("Error")
        .to_string()
}

/// The slew planner's defaults with a configuration's order, points and feasibility, on
/// one thread (the campaign runs cases in parallel).
fn slew_settings(c: &Config) -> SlewSettings {
    SlewSettings {
        order: c.order,
        points: c.points,
        feasibility: c.feasibility,
        threads: 1,
        ..SlewSettings::default()
    }
}

/// Plan and check one slew.
fn run_case(m: &Maneuver, c: &Config) -> (CaseOutcome, f64) {
    let settings = slew_settings(c);
    let t = Instant::now();
    let r = catch_unwind(AssertUnwindSafe(|| solve(m, &settings)));
    let time = t.elapsed().as_secs_f64();
    let outcome = match r {
        Err(p) => CaseOutcome::Panic(panic_message(&p)),
        Ok(Err(e)) => CaseOutcome::Failed(error_kind(&e), e.to_string()),
        Ok(Ok(sol)) if !sol.status.is_converged() => CaseOutcome::Failed(
            format!("{:?}", sol.status),
            format!("t_f {} after {} iterations", sol.tf, sol.iterations),
        ),
        Ok(Ok(sol)) => match catch_unwind(AssertUnwindSafe(|| sol.verify())) {
            Err(p) => CaseOutcome::Panic(panic_message(&p)),
            Ok(Err(e)) => CaseOutcome::Failed("VerifyError".into(), e.to_string()),
            Ok(Ok(check)) if check.passed => CaseOutcome::Verified,
            Ok(Ok(check)) => CaseOutcome::Failed("Unverified".into(), format!("{check:?}")),
        },
    };
    (outcome, time)
}

/// Plan and check one transfer.
fn run_transfer(t: &Transfer, c: &Config) -> (CaseOutcome, f64) {
    let settings = TransferSettings {
        order: c.order,
        plan: PlanSettings {
            points: c.points,
            feasibility: c.feasibility,
            threads: 1,
            ..PlanSettings::default()
        },
    };
    let start = Instant::now();
    let r = catch_unwind(AssertUnwindSafe(|| translation::solve(t, &settings)));
    let time = start.elapsed().as_secs_f64();
    let outcome = match r {
        Err(p) => CaseOutcome::Panic(panic_message(&p)),
        Ok(Err(e)) => CaseOutcome::Failed("TransferError".into(), e.to_string()),
        Ok(Ok(sol)) if !sol.status.is_converged() => CaseOutcome::Failed(
            format!("{:?}", sol.status),
            format!("t_f {} after {} iterations", sol.tf, sol.iterations),
        ),
        Ok(Ok(sol)) => match catch_unwind(AssertUnwindSafe(|| sol.verify())) {
            Err(p) => CaseOutcome::Panic(panic_message(&p)),
            Ok(Err(e)) => CaseOutcome::Failed("VerifyError".into(), e.to_string()),
            Ok(Ok(check)) if check.passed => CaseOutcome::Verified,
            Ok(Ok(check)) => CaseOutcome::Failed("Unverified".into(), format!("{check:?}")),
        },
    };
    (outcome, time)
}

/// Plan and check one docking (the case's order, points and feasibility; the rest default).
fn run_docking(d: &Docking, c: &Config) -> (CaseOutcome, f64) {
    let plan = translation::docking::default_plan();
    let settings = DockingSettings {
        order: c.order,
        plan: PlanSettings {
            points: c.points,
            feasibility: c.feasibility,
            threads: 1,
            ..plan
        },
        ..DockingSettings::default()
    };
    let start = Instant::now();
    let r = catch_unwind(AssertUnwindSafe(|| {
        translation::docking::solve(d, &settings)
    }));
    let time = start.elapsed().as_secs_f64();
    let outcome = match r {
        Err(p) => CaseOutcome::Panic(panic_message(&p)),
        Ok(Err(e)) => CaseOutcome::Failed("TransferError".into(), e.to_string()),
        Ok(Ok(sol)) if !sol.status.is_converged() => CaseOutcome::Failed(
            format!("{:?}", sol.status)
                .split('(')
                .next()
                .unwrap_or("")
                .to_string(),
            format!("t_f {} after {} iterations", sol.tf, sol.iterations),
        ),
        Ok(Ok(sol)) => match catch_unwind(AssertUnwindSafe(|| sol.verify())) {
            Err(p) => CaseOutcome::Panic(panic_message(&p)),
            Ok(Err(e)) => CaseOutcome::Failed("VerifyError".into(), e.to_string()),
            Ok(Ok(check)) if check.passed && sol.tf.is_finite() => CaseOutcome::Verified,
            Ok(Ok(check)) => CaseOutcome::Failed("Unverified".into(), format!("{check:?}")),
        },
    };
    (outcome, time)
}

/// Fly one closed-loop case (the case's order, points and feasibility): verified when it
/// reaches its target; a reached run with a non-finite number is a wrong answer.
fn run_simulation(m: &Maneuver, sim: &ClosedLoopSettings, c: &Config) -> (CaseOutcome, f64) {
    let plan = slew_settings(c);
    let start = Instant::now();
    let r = catch_unwind(AssertUnwindSafe(|| simulate(m, &plan, sim)));
    let time = start.elapsed().as_secs_f64();
    let outcome = match r {
        Err(p) => CaseOutcome::Panic(panic_message(&p)),
        Ok(Err(e)) => CaseOutcome::Failed(
            format!("{e:?}")
                .split(['(', ' ', '{'])
                .next()
                .unwrap_or("Error")
                .to_string(),
            e.to_string(),
        ),
        Ok(Ok(run)) => {
            let s = &run.summary;
            let finite = s.final_attitude_error_deg.is_finite()
                && s.final_rate_error.is_finite()
                && s.tf_planned.is_finite();
            match (s.reached, finite) {
                (true, true) => CaseOutcome::Verified,
                (true, false) => CaseOutcome::Failed("Unverified".into(), format!("{s:?}")),
                (false, _) => CaseOutcome::Failed(
                    "NotReached".into(),
                    format!(
                        "{} deg, {} rad/s off; replan period {} s: {} replans applied, {} over budget, {} failed; saturated {:.2} of {:.2} s",
                        s.final_attitude_error_deg,
                        s.final_rate_error,
                        sim.replan_period,
                        s.replans,
                        s.replans_missed,
                        s.replans_failed,
                        s.saturated_time_s,
                        s.tf_planned
                    ),
                ),
            }
        }
    };
    (outcome, time)
}

fn panic_message(p: &Box<dyn std::any::Any + Send>) -> String {
    p.downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| p.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "panic".into())
}

/// Run a campaign.
pub fn run(o: &CampaignOptions) -> Report {
    let start = Instant::now();
    let configs: Vec<Config> = o
        .orders
        .iter()
        .flat_map(|&order| {
            o.feasibilities.iter().map(move |&feasibility| Config {
                order,
                points: o.points,
                feasibility,
            })
        })
        .collect();
    let threads = if o.threads == 0 {
        std::thread::available_parallelism().map_or(1, |n| n.get())
    } else {
        o.threads
    };
    // (maneuver, config) -> (outcome, time), filled by the workers
    let results: Mutex<Vec<Option<(CaseOutcome, f64)>>> =
        Mutex::new(vec![None; o.count * configs.len()]);
    let next = AtomicUsize::new(0);
    let done = AtomicUsize::new(0);
    let last_report = Mutex::new(Instant::now());
    let work = || loop {
        let i = next.fetch_add(1, Ordering::Relaxed);
        if i >= o.count {
            break;
        }
        let case: Result<Case, String> = match o.model {
            CampaignModel::Attitude => campaign_maneuver(o.seed, i as u64)
                .map(|m| Case::Slew(Box::new(m.maneuver)))
                .map_err(|e| e.to_string()),
            CampaignModel::Translation => campaign_transfer(o.seed, i as u64)
                .map(|t| Case::Transfer(Box::new(t)))
                .map_err(|e| e.to_string()),
            CampaignModel::Docking => campaign_docking(o.seed, i as u64)
                .map(|d| Case::Docking(Box::new(d)))
                .map_err(|e| e.to_string()),
            CampaignModel::Simulate => campaign_simulation(o.seed, i as u64)
                .map(|c| Case::Simulation(Box::new(c)))
                .map_err(|e| e.to_string()),
        };
        for (k, c) in configs.iter().enumerate() {
            let r = match &case {
                Ok(Case::Slew(m)) => run_case(m, c),
                Ok(Case::Transfer(t)) => run_transfer(t, c),
                Ok(Case::Docking(d)) => run_docking(d, c),
                Ok(Case::Simulation(b)) => run_simulation(&b.0, &b.1, c),
                Err(e) => (CaseOutcome::Failed("Generator".into(), e.clone()), 0.0),
            };
            if o.verbose {
                let what = match &r.0 {
                    CaseOutcome::Verified => None,
                    CaseOutcome::Failed(kind, msg) => Some(format!("{kind}: {msg}")),
                    CaseOutcome::Panic(msg) => Some(format!("panic: {msg}")),
                };
                if let Some(w) = what {
                    eprintln!("maneuver {i} order {} {:?}: {w}", c.order, c.feasibility);
                }
            }
            if let Ok(mut v) = results.lock() {
                v[i * configs.len() + k] = Some(r);
            }
        }
        let finished = done.fetch_add(1, Ordering::Relaxed) + 1;
        if o.progress {
            if let Ok(mut last) = last_report.try_lock() {
                if last.elapsed().as_secs_f64() >= 10.0 {
                    *last = Instant::now();
                    eprintln!(
                        "campaign: {finished} of {} maneuvers in {:.0} s",
                        o.count,
                        start.elapsed().as_secs_f64()
                    );
                }
            }
        }
    };
    std::thread::scope(|s| {
        for _ in 1..threads {
            s.spawn(work);
        }
        work();
    });
    let results = results.into_inner().unwrap_or_default();
    let mut per: Vec<ConfigReport> = configs
        .iter()
        .map(|&config| ConfigReport {
            config,
            count: 0,
            verified: 0,
            failures: BTreeMap::new(),
            panics: 0,
            solve_time_s: Percentiles::of(&[]),
        })
        .collect();
    let mut times: Vec<Vec<f64>> = vec![Vec::new(); configs.len()];
    let mut failed_cases = Vec::new();
    for (j, r) in results.into_iter().enumerate() {
        let (index, k) = ((j / configs.len()) as u64, j % configs.len());
        let Some((outcome, time)) = r else { continue };
        let rep = &mut per[k];
        rep.count += 1;
        times[k].push(time);
        match outcome {
            CaseOutcome::Verified => rep.verified += 1,
            CaseOutcome::Failed(kind, message) => {
                *rep.failures.entry(kind.clone()).or_default() += 1;
                failed_cases.push(FailedCase {
                    index,
                    config: configs[k],
                    kind,
                    message,
                });
            }
            CaseOutcome::Panic(message) => {
                rep.panics += 1;
                failed_cases.push(FailedCase {
                    index,
                    config: configs[k],
                    kind: "panic".into(),
                    message,
                });
            }
        }
    }
    for (rep, t) in per.iter_mut().zip(&times) {
        rep.solve_time_s = Percentiles::of(t);
    }
    let mut failures = BTreeMap::new();
    for rep in &per {
        for (k, v) in &rep.failures {
            *failures.entry(k.clone()).or_default() += v;
        }
    }
    let count: usize = per.iter().map(|r| r.count).sum();
    let verified: usize = per.iter().map(|r| r.verified).sum();
    let all: Vec<f64> = times.concat();
    Report {
        model: o.model,
        seed: o.seed,
        maneuvers: o.count,
        count,
        verified,
        verified_fraction: if count == 0 {
            0.0
        } else {
            verified as f64 / count as f64
        },
        unverified: failures.get("Unverified").copied().unwrap_or(0),
        failures,
        panics: per.iter().map(|r| r.panics).sum(),
        solve_time_s: Percentiles::of(&all),
        configs: per,
        failed_cases,
        wall_time_s: start.elapsed().as_secs_f64(),
        max_resident_mb: peak_resident_mb(),
    }
}

/// The report as a table for the terminal.
pub fn table(r: &Report) -> String {
    let mut s = format!(
        "{} {:?} maneuvers (seed {}), {} cases in {:.1} s\n| order | feasibility | cases | verified | failures | panics | p50 (ms) | p90 (ms) | p99 (ms) | max (ms) |\n|---|---|---|---|---|---|---|---|---|---|\n",
        r.maneuvers, r.model, r.seed, r.count, r.wall_time_s
    );
    for c in &r.configs {
        let f: Vec<String> = c.failures.iter().map(|(k, v)| format!("{k} {v}")).collect();
        s.push_str(&format!(
            "| {} | {} | {} | {} ({:.2} %) | {} | {} | {:.1} | {:.1} | {:.1} | {:.1} |\n",
            c.config.order,
            format!("{:?}", c.config.feasibility).to_lowercase(),
            c.count,
            c.verified,
            100.0 * c.verified as f64 / c.count.max(1) as f64,
            if f.is_empty() {
                "-".into()
            } else {
                f.join(", ")
            },
            c.panics,
            1e3 * c.solve_time_s.p50,
            1e3 * c.solve_time_s.p90,
            1e3 * c.solve_time_s.p99,
            1e3 * c.solve_time_s.max,
        ));
    }
    s.push_str(&format!(
        "all: {} of {} converged and verified ({:.3} %), {} unverified successes, {} panics; peak resident memory {}\n",
        r.verified,
        r.count,
        100.0 * r.verified_fraction,
        r.unverified,
        r.panics,
        r.max_resident_mb.map_or("-".into(), |m| format!("{m:.0} MB"))
    ));
    s
}

// The generator and the settings comparison of the start study (`examples/start_study.rs`):
// about a random axis from the identity, 30-180 deg.

/// A random slew of seed `seed`: a uniform axis, an angle of 30-180 deg from the identity,
/// principal moments of inertia in `[0.5, 3]`, unit torque bounds. With probability
/// `track_fraction` it is track-to-track, with body rates in `[-0.05, 0.05]` rad/s per axis
/// at both ends, otherwise rest-to-rest (the rest-to-rest maneuvers of a seed do not depend
/// on `track_fraction` being 0 or not).
pub fn random_maneuver(seed: u64, track_fraction: f64) -> Result<Maneuver, AttitudeError> {
    let mut rng = SplitMix64::new(seed);
    let mut r = || rng.uniform();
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
    fn maneuvers_are_deterministic_and_cover_the_distribution() {
        let ms: Vec<CampaignManeuver> =
            (0..400).map(|i| campaign_maneuver(3, i).unwrap()).collect();
        assert_eq!(ms[17], campaign_maneuver(3, 17).unwrap());
        assert_ne!(ms[17], campaign_maneuver(4, 17).unwrap());
        let tracks = ms.iter().filter(|m| !m.maneuver.rest_to_rest()).count();
        assert!((80..=160).contains(&tracks), "{tracks}");
        let full = ms.iter().filter(|m| m.full_inertia).count();
        assert!((150..=250).contains(&full), "{full}");
        let big = ms.iter().filter(|m| m.maneuver.angle() > 2.5).count();
        assert!(big > 100, "{big}");
        for m in &ms {
            let m = &m.maneuver;
            let b = m.bounds;
            assert!(b
                .max
                .iter()
                .chain(&b.min)
                .all(|v| (0.5..=2.0).contains(&v.abs())));
            // the held boundary rates need at most half of the bounds
            for w in [m.w0, m.wf] {
                let g = m.body.torque(w, [0.0; 3]);
                assert!((0..3).all(|i| g[i].abs() <= 0.5 * b.max[i].min(-b.min[i]) + 1e-12));
            }
            assert!((m.q0.norm_sq() - 1.0).abs() < 1e-12);
        }
    }

    #[test]
    fn transfers_are_deterministic_and_valid() {
        let ts: Vec<Transfer> = (0..300).map(|i| campaign_transfer(5, i).unwrap()).collect();
        assert_eq!(ts[9], campaign_transfer(5, 9).unwrap());
        let keep = ts.iter().filter(|t| t.keep_out.is_some()).count();
        assert!((50..=140).contains(&keep), "{keep}");
        let cw = ts
            .iter()
            .filter(|t| matches!(t.dynamics, Dynamics::ClohessyWiltshire { .. }))
            .count();
        assert!((100..=200).contains(&cw), "{cw}");
        let r = run(&CampaignOptions {
            model: CampaignModel::Translation,
            count: 3,
            seed: 1,
            orders: vec![5],
            feasibilities: vec![Feasibility::Continuous],
            points: 25,
            threads: 2,
            verbose: false,
            progress: false,
        });
        assert_eq!((r.count, r.panics, r.unverified), (3, 0, 0));
    }

    #[test]
    fn a_small_campaign_verifies_and_reports() {
        let r = run(&CampaignOptions {
            model: CampaignModel::Attitude,
            count: 3,
            seed: 1,
            orders: vec![5],
            feasibilities: vec![Feasibility::Points, Feasibility::Continuous],
            points: 25,
            threads: 2,
            verbose: false,
            progress: false,
        });
        assert_eq!((r.maneuvers, r.count, r.configs.len()), (3, 6, 2));
        assert_eq!(
            r.verified + r.failures.values().sum::<usize>() + r.panics,
            6
        );
        assert_eq!(r.panics, 0);
        assert_eq!(r.unverified, 0);
        assert!(r.solve_time_s.p50 > 0.0 && r.solve_time_s.p50 <= r.solve_time_s.max);
        assert!(table(&r).contains("| 5 | continuous | 3 |"));
    }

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

    /// Two closed-loop cases that used to end far off without any model error: a
    /// track-to-track slew whose target moves on at its final rate after the plan's end, and
    /// a near-180 deg slew whose replans end later than the first plan (the run follows the
    /// last plan to its end).
    #[test]
    fn closed_loop_cases_reach_their_targets_without_model_errors() {
        let plan = SlewSettings {
            order: 5,
            points: 25,
            ..SlewSettings::default()
        };
        let exact = |sim: ClosedLoopSettings| ClosedLoopSettings {
            inertia_error: InertiaError::PerAxis([0.0; 3]),
            disturbance_torque: [0.0; 3],
            noise_attitude_deg: 0.0,
            noise_rate: 0.0,
            ..sim
        };
        let (m, sim) = campaign_simulation(1, 8).unwrap();
        assert!(m.wf != [0.0; 3]);
        let r = simulate(
            &m,
            &plan,
            &ClosedLoopSettings {
                replan_period: 0.0,
                ..exact(sim)
            },
        )
        .unwrap();
        assert!(r.summary.reached, "{:?}", r.summary);
        let (m, sim) = campaign_simulation(1, 31).unwrap();
        let r = simulate(&m, &plan, &exact(sim)).unwrap();
        assert!(r.summary.reached, "{:?}", r.summary);
        // (its replans end later than the first plan: the run follows the last one)
        assert!(
            r.summary.end_time_s > r.summary.tf_planned + 0.5 + 1.0,
            "{:?}",
            r.summary
        );
    }
}
