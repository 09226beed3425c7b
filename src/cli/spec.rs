//! The `idvd solve` specification (TOML), validated key by key into a maneuver and a
//! method. Every error names the key at fault; nothing the user wrote is changed or
//! ignored: keys that do not apply to the chosen method are errors too.
use super::docking::DockingSpec;
use super::reader::{err, parse_toml, short, short_list, Section, SpecError, VectorOrMatrix};
use attitude::slew::{Feasibility, Maneuver, Pin, SlewSettings, MAX_ORDER};
use attitude::time_optimal::ReferenceSettings;
use attitude::{AttitudeError, RigidBody, TorqueBounds};
use flatness_core::{SpeedLaw, SpeedLawKind};
use solvers::idvd::{Objective, PlanSettings, MAX_FREE};
use translation::{Dynamics, KeepOut, Transfer, TransferProblem, TransferSettings};

/// Largest number of evaluation points (`method.points`).
pub const MAX_POINTS: usize = 10_000;
/// Largest number of starts (`method.starts`).
pub const MAX_STARTS: usize = 256;
/// Largest number of collocation nodes (`method.nodes`).
pub const MAX_NODES: usize = 400;
/// Fewest collocation nodes.
pub const MIN_NODES: usize = 4;
/// Largest SQP iteration limit of the pseudospectral solve (`method.max_iter`).
pub const MAX_ITER: usize = 10_000;
/// Range of principal moments of inertia and of torque-bound magnitudes the numerics are
/// tested on (any consistent units).
pub const MAGNITUDE: (f64, f64) = (1e-12, 1e12);
/// Largest ratio between principal moments, and between torque-bound magnitudes.
pub const MAX_RATIO: f64 = 1e6;
/// Range of the bound-limited angular accelerations `bound_i / I_ii`, rad/s^2 (time scales
/// of 1e-4 to 1e4 s).
pub const ACCELERATION: (f64, f64) = (1e-8, 1e8);
/// Largest boundary body rate per axis, rad/s.
pub const MAX_RATE: f64 = 1e3;

/// A validated spec.
#[derive(Debug, Clone, PartialEq)]
pub enum Spec {
    /// `model = "attitude"` (the default): a rigid-body slew.
    Attitude(Box<AttitudeSpec>),
    /// `model = "translation"`: a point-mass transfer.
    Translation(Box<TranslationSpec>),
    /// `model = "docking"`: a 6-DOF chaser docking with a tumbling target.
    Docking(Box<DockingSpec>),
}

/// A translation spec: `[vehicle]`, `[dynamics]`, `[boundary]`, `[keep_out]`, `[method]`.
#[derive(Debug, Clone, PartialEq)]
pub struct TranslationSpec {
    /// The transfer.
    pub transfer: Transfer,
    /// The planner settings (for `name = "pseudospectral"`: of its IDVD warm start).
    pub settings: TransferSettings,
    /// `name = "pseudospectral"`: the true minimum-time transfer's settings.
    pub reference: Option<translation::reference::ReferenceSettings>,
}

/// An attitude spec: `[body]`, `[boundary]`, `[method]`.
#[derive(Debug, Clone, PartialEq)]
pub struct AttitudeSpec {
    /// The maneuver of `[body]` and `[boundary]`.
    pub maneuver: Maneuver,
    /// The method of `[method]`.
    pub method: AttitudeMethod,
}

/// How the slew is planned.
#[derive(Debug, Clone, PartialEq)]
pub enum AttitudeMethod {
    /// `name = "idvd"`.
    Idvd(SlewSettings),
    /// `name = "eigenaxis"`: the rest-to-rest bang-bang baseline, sampled at `points`.
    Eigenaxis {
        /// Rows of the trajectory output.
        points: usize,
    },
    /// `name = "pseudospectral"`: the true minimum-time slew.
    Pseudospectral {
        /// Transcription and solver settings.
        settings: ReferenceSettings,
        /// The initial guess.
        start: ReferenceStart,
    },
}

/// The initial guess of the pseudospectral solve.
#[derive(Debug, Clone, PartialEq)]
pub enum ReferenceStart {
    /// The IDVD solution of the spec's IDVD keys.
    Idvd(Box<SlewSettings>),
    /// The eigenaxis slew, perturbed off its symmetric KKT point.
    Eigenaxis,
}

impl ReferenceStart {
    /// `"idvd"` or `"eigenaxis"`.
    pub fn name(&self) -> &'static str {
        match self {
            ReferenceStart::Idvd(_) => "idvd",
            ReferenceStart::Eigenaxis => "eigenaxis",
        }
    }
}

const ROOT_KEYS: &[&str] = &["model", "body", "boundary", "method"];
const TRANSLATION_ROOT_KEYS: &[&str] = &[
    "model", "vehicle", "dynamics", "boundary", "keep_out", "method",
];
const VEHICLE_KEYS: &[&str] = &["mass", "force_max", "force_norm_max"];
const DYNAMICS_KEYS: &[&str] = &["kind", "mean_motion"];
const TRANSLATION_BOUNDARY_KEYS: &[&str] = &["r0", "v0", "rf", "vf", "a0", "af"];
const KEEP_OUT_KEYS: &[&str] = &["center", "radius"];
const BODY_KEYS: &[&str] = &["inertia", "torque_max", "torque_min"];
const BOUNDARY_KEYS: &[&str] = &["q0", "qf", "w0", "wf"];
/// The keys of the IDVD planner (also the warm start of the pseudospectral solve).
const IDVD_KEYS: &[&str] = &[
    "preset",
    "order",
    "points",
    "speed_law",
    "law_degree",
    "law_pieces",
    "feasibility",
    "starts",
    "polish",
    "seed",
    "pin",
    "objective",
    "tf",
    "effort_weight",
];
/// The keys of the pseudospectral solve.
const PS_KEYS: &[&str] = &["nodes", "collocation", "start", "coarse_nodes", "max_iter"];
const PIN_KEYS: &[&str] = &["at", "derivative", "value"];

impl Spec {
    /// Parse and validate TOML text.
    pub fn parse(text: &str) -> Result<Self, SpecError> {
        Self::from_table(&parse_toml(text)?)
    }

    /// Validate a parsed TOML table.
    pub fn from_table(root: &toml::Table) -> Result<Self, SpecError> {
        let root = root.clone();
        // (the model picks the tables; read it first, whatever else is there)
        let model = Section::new(
            "",
            &root,
            &root.keys().map(|k| k.as_str()).collect::<Vec<_>>(),
        )?
        .choice("model", &["attitude", "translation", "docking"])?
        .unwrap_or("attitude");
        if model == "docking" {
            let top = Section::new("", &root, super::docking::ROOT_KEYS)?;
            return super::docking::docking_spec(&top).map(|d| Spec::Docking(Box::new(d)));
        }
        if model == "translation" {
            let top = Section::new("", &root, TRANSLATION_ROOT_KEYS)?;
            return translation_spec(&top).map(|t| Spec::Translation(Box::new(t)));
        }
        let top = Section::new("", &root, ROOT_KEYS)?;
        attitude(&top).map(|a| Spec::Attitude(Box::new(a)))
    }
}

fn attitude(top: &Section) -> Result<AttitudeSpec, SpecError> {
    let body_sec = top.section_req("body", BODY_KEYS)?;
    let (body, bounds) = body(&body_sec)?;
    let b = top.section_req("boundary", BOUNDARY_KEYS)?;
    let q0 = b.vector_req::<4>("q0")?;
    let qf = b.vector_req::<4>("qf")?;
    attitude::Quat::unit(q0, "q0").map_err(|e| err("boundary.q0", e))?;
    attitude::Quat::unit(qf, "qf").map_err(|e| err("boundary.qf", e))?;
    let mut rates = [[0.0; 3]; 2];
    for (w, k) in rates.iter_mut().zip(["w0", "wf"]) {
        if let Some(v) = b.vector::<3>(k)? {
            if v.iter().any(|x| x.abs() > MAX_RATE) {
                return Err(err(
                    &b.key(k),
                    format!(
                        "body rates above {} rad/s per axis are not supported, got {}",
                        short(MAX_RATE),
                        short_list(&v)
                    ),
                ));
            }
            *w = v;
        }
    }
    let maneuver =
        Maneuver::new(body, bounds, q0, qf, rates[0], rates[1]).map_err(|e| match e {
            AttitudeError::ZeroManeuver { .. } => err("boundary.qf", e),
            other => err("boundary", other),
        })?;
    let empty = toml::Table::new();
    let all_method_keys: Vec<&str> = ["name"]
        .iter()
        .chain(IDVD_KEYS)
        .chain(PS_KEYS)
        .copied()
        .collect();
    let m = match top.section("method", &all_method_keys)? {
        Some(s) => s,
        None => Section::new("method", &empty, &all_method_keys)?,
    };
    let name = m
        .choice("name", &["idvd", "eigenaxis", "pseudospectral"])?
        .unwrap_or("idvd");
    let method = match name {
        "eigenaxis" => {
            not_applicable(&m, name, &all_method_keys, &["name", "points"])?;
            if !maneuver.rest_to_rest() {
                let k = if maneuver.w0 != [0.0; 3] { "w0" } else { "wf" };
                return Err(err(
                    &format!("boundary.{k}"),
                    "the eigenaxis baseline is rest to rest: w0 and wf must be zero",
                ));
            }
            AttitudeMethod::Eigenaxis {
                points: m.count("points", 2, MAX_POINTS)?.unwrap_or(DEFAULT_POINTS),
            }
        }
        "pseudospectral" => {
            let start = m.choice("start", &["idvd", "eigenaxis"])?.unwrap_or("idvd");
            if start == "eigenaxis" {
                let mut applies = vec!["name"];
                applies.extend(PS_KEYS);
                not_applicable(
                    &m,
                    "pseudospectral\" with start = \"eigenaxis",
                    &all_method_keys,
                    &applies,
                )?;
            }
            let settings = reference_settings(&m)?;
            let start = if start == "idvd" {
                ReferenceStart::Idvd(Box::new(slew_settings(&m, &maneuver)?))
            } else {
                ReferenceStart::Eigenaxis
            };
            AttitudeMethod::Pseudospectral { settings, start }
        }
        _ => {
            let mut applies = vec!["name"];
            applies.extend(IDVD_KEYS);
            not_applicable(&m, name, &all_method_keys, &applies)?;
            AttitudeMethod::Idvd(slew_settings(&m, &maneuver)?)
        }
    };
    Ok(AttitudeSpec { maneuver, method })
}

/// The first key of `m` that is a method key but not one of `applies`.
fn not_applicable(
    m: &Section,
    name: &str,
    all: &[&str],
    applies: &[&str],
) -> Result<(), SpecError> {
    let extra: Vec<&str> = all
        .iter()
        .copied()
        .filter(|k| !applies.contains(k))
        .collect();
    if let Some(k) = m.present(&extra).first() {
        return Err(err(
            &m.key(k),
            format!(
                "does not apply to name = \"{name}\" (its keys: {})",
                applies.join(", ")
            ),
        ));
    }
    Ok(())
}

/// `inertia` of a section: principal moments or a full symmetric matrix, positive definite,
/// within the ranges the numerics carry.
pub(super) fn inertia(s: &Section) -> Result<RigidBody, SpecError> {
    let ik = s.key("inertia");
    let inertia = s
        .vector_or_matrix("inertia")?
        .ok_or_else(|| err(&ik, "missing (required)"))?;
    let matrix = match inertia {
        VectorOrMatrix::Vector(d) => {
            if d.iter().any(|&x| x <= 0.0) {
                return Err(err(
                    &ik,
                    format!("principal moments must be positive, got {}", short_list(&d)),
                ));
            }
            [[d[0], 0.0, 0.0], [0.0, d[1], 0.0], [0.0, 0.0, d[2]]]
        }
        VectorOrMatrix::Matrix(m) => m,
    };
    let body = RigidBody::new(matrix).map_err(|e| err(&ik, e))?;
    let eig = nalgebra::Matrix3::from_fn(|i, j| matrix[i][j])
        .symmetric_eigenvalues()
        .iter()
        .copied()
        .collect::<Vec<f64>>();
    let (lo, hi) = eig
        .iter()
        .fold((f64::INFINITY, 0.0f64), |(a, b), &x| (a.min(x), b.max(x)));
    in_range(&ik, "principal moments", lo, hi)?;
    // a rigid body's principal moments obey the triangle inequality, I_k <= I_i + I_j (each
    // is the integral of the squared distance to its axis; equality is a flat body)
    let sum: f64 = eig.iter().sum();
    if hi > (sum - hi) * (1.0 + 1e-9) {
        return Err(err(
            &ik,
            format!(
                "principal moments {} break the triangle inequality (the largest exceeds the sum of the others): no rigid body has them",
                short_list(&eig)
            ),
        ));
    }
    Ok(body)
}

/// `[body]`: the rigid body and its torque bounds, within the ranges the numerics carry.
pub(super) fn body(s: &Section) -> Result<(RigidBody, TorqueBounds), SpecError> {
    let body = inertia(s)?;
    let matrix = body.inertia();
    let tmax = s.vector_req::<3>("torque_max")?;
    if tmax.iter().any(|&v| v <= 0.0) {
        return Err(err(
            &s.key("torque_max"),
            format!("must be positive, got {}", short_list(&tmax)),
        ));
    }
    let tmin = match s.vector::<3>("torque_min")? {
        Some(v) => {
            if v.iter().any(|&x| x >= 0.0) {
                return Err(err(
                    &s.key("torque_min"),
                    format!("must be negative, got {}", short_list(&v)),
                ));
            }
            v
        }
        None => tmax.map(|v| -v),
    };
    let mags: Vec<f64> = tmax.iter().chain(&tmin).map(|v| v.abs()).collect();
    let (blo, bhi) = mags
        .iter()
        .fold((f64::INFINITY, 0.0f64), |(a, b), &x| (a.min(x), b.max(x)));
    let bk = if s.has("torque_min") && tmin.iter().any(|v| v.abs() == blo || v.abs() == bhi) {
        s.key("torque_min")
    } else {
        s.key("torque_max")
    };
    in_range(&bk, "torque bounds", blo, bhi)?;
    for i in 0..3 {
        let a = tmax[i].min(-tmin[i]) / matrix[i][i];
        if !(ACCELERATION.0..=ACCELERATION.1).contains(&a) {
            return Err(err(
                &s.key("torque_max"),
                format!(
                    "bound over inertia on axis {i} gives an angular acceleration of {} rad/s^2; \
                     {}..{} rad/s^2 is supported (check the units of body.inertia and body.torque_max)",
                    short(a),
                    short(ACCELERATION.0),
                    short(ACCELERATION.1)
                ),
            ));
        }
    }
    let bounds = TorqueBounds::new(tmin, tmax).map_err(|e| err(&s.key("torque_min"), e))?;
    Ok((body, bounds))
}

/// Magnitudes within [`MAGNITUDE`] and their ratio within [`MAX_RATIO`].
fn in_range(key: &str, what: &str, lo: f64, hi: f64) -> Result<(), SpecError> {
    if lo < MAGNITUDE.0 || hi > MAGNITUDE.1 {
        return Err(err(
            key,
            format!(
                "{what} must lie in {}..{}, got {}..{}",
                short(MAGNITUDE.0),
                short(MAGNITUDE.1),
                short(lo),
                short(hi)
            ),
        ));
    }
    if hi / lo > MAX_RATIO {
        return Err(err(
            key,
            format!(
                "{what} span a ratio of {}; at most {} is supported",
                short(hi / lo),
                short(MAX_RATIO)
            ),
        ));
    }
    Ok(())
}

const DEFAULT_POINTS: usize = 100;

/// The generic planner's keys of `[method]`, for a model whose curves have the given
/// order limits.
pub(super) struct PlannerKeys {
    pub(super) order: usize,
    pub(super) plan: PlanSettings,
}

/// What `preset = "near-optimal"` sets for one model (explicit keys override it): the order
/// and speed law measured closest to the optimum at sub-second to second solve times
/// (`docs/speed_laws.md`). `preset = "fast"` is the defaults: order 5, Eq. 20.
#[derive(Debug, Clone, Copy)]
pub(super) struct NearOptimal {
    pub(super) order: usize,
    pub(super) speed_law: SpeedLawKind,
}

/// Refuse a Bernstein or B-spline law whose parameters, with the model's boundary block of
/// `block` entries at the chosen order, exceed the planner's [`MAX_FREE`] free variables
/// (the key at fault is the law's size).
pub(super) fn check_law_size(
    m: &Section,
    order: usize,
    block: usize,
    law: SpeedLawKind,
) -> Result<(), SpecError> {
    let key = match law {
        SpeedLawKind::Bernstein { .. } => "law_degree",
        SpeedLawKind::BSpline { .. } => "law_pieces",
        _ => return Ok(()),
    };
    let total = block + law.n_params();
    if total > MAX_FREE {
        return Err(err(
            &m.key(key),
            format!(
                "order {order} varies {block} boundary derivatives; with the law's {} parameters \
                 that is {total} free variables, at most {MAX_FREE}: a smaller law or a lower order",
                law.n_params()
            ),
        ));
    }
    Ok(())
}

/// The cubic B-spline law on 8 pieces, the rich law of the presets.
pub(super) const PRESET_LAW: SpeedLawKind = SpeedLawKind::BSpline {
    degree: 3,
    pieces: 8,
};

pub(super) fn planner_keys(
    m: &Section,
    max_order: usize,
    near: NearOptimal,
) -> Result<PlannerKeys, SpecError> {
    let d = PlanSettings::default();
    let (default_order, default_law) = match m.choice("preset", &["fast", "near-optimal"])? {
        Some("near-optimal") => (near.order, near.speed_law),
        _ => (5, d.speed_law),
    };
    let speed_law = speed_law_keys(m, default_law)?;
    let order = match m.integer("order", i64::MIN, i64::MAX)? {
        None => default_order,
        Some(o) if o < 3 || o % 2 == 0 || o > max_order as i64 => {
            return Err(err(
                &m.key("order"),
                format!("must be odd, 3..={max_order}, got {o}"),
            ))
        }
        Some(o) => o as usize,
    };
    let points = m.count("points", 2, MAX_POINTS)?.unwrap_or(DEFAULT_POINTS);
    let feasibility = match m.choice("feasibility", &["continuous", "points"])? {
        Some("points") => Feasibility::Points,
        Some(_) => Feasibility::Continuous,
        None => d.feasibility,
    };
    let starts = m.count("starts", 1, MAX_STARTS)?.unwrap_or(d.starts);
    let polish = match m.count("polish", 1, MAX_STARTS)? {
        Some(p) if p > starts => {
            return Err(err(
                &m.key("polish"),
                format!("at most method.starts ({starts}) starts can be polished, got {p}"),
            ))
        }
        Some(p) => p,
        // (the default polishes every start up to the default count)
        None => d.polish.min(starts),
    };
    let seed = m
        .integer("seed", 0, i64::MAX)?
        .map(|s| s as u64)
        .unwrap_or(d.seed);
    let objective = match m.choice("objective", &["time", "effort", "time-effort"])? {
        None | Some("time") => {
            for k in ["tf", "effort_weight"] {
                if m.has(k) {
                    return Err(err(
                        &m.key(k),
                        "applies only to objective = \"effort\" (tf) or \"time-effort\" (effort_weight)",
                    ));
                }
            }
            Objective::Time
        }
        Some("effort") => {
            if m.has("effort_weight") {
                return Err(err(
                    &m.key("effort_weight"),
                    "applies only to objective = \"time-effort\"",
                ));
            }
            let tf = m.number("tf")?.ok_or_else(|| {
                err(
                    &m.key("tf"),
                    "missing: objective = \"effort\" minimises the effort at this fixed t_f (s)",
                )
            })?;
            if !(tf > 0.0 && tf <= 1e7) {
                return Err(err(
                    &m.key("tf"),
                    format!("must be in (0, 1e7] s, got {}", short(tf)),
                ));
            }
            Objective::Effort { tf }
        }
        Some(_) => {
            if m.has("tf") {
                return Err(err(&m.key("tf"), "applies only to objective = \"effort\""));
            }
            let w = m.number("effort_weight")?.ok_or_else(|| {
                err(
                    &m.key("effort_weight"),
                    "missing: objective = \"time-effort\" minimises t_f + effort_weight * effort",
                )
            })?;
            if !(0.0..=1e12).contains(&w) {
                return Err(err(
                    &m.key("effort_weight"),
                    format!("must be in 0..=1e12, got {}", short(w)),
                ));
            }
            Objective::TimeAndEffort { effort_weight: w }
        }
    };
    Ok(PlannerKeys {
        order,
        plan: PlanSettings {
            points,
            speed_law,
            feasibility,
            objective,
            starts,
            polish,
            seed,
            ..d
        },
    })
}

/// Default degree of `speed_law = "bernstein"`.
const DEFAULT_BERNSTEIN_DEGREE: usize = 6;
/// Default degree of `speed_law = "bspline"`.
const DEFAULT_BSPLINE_DEGREE: usize = 3;
/// Default piece count of `speed_law = "bspline"`.
const DEFAULT_BSPLINE_PIECES: usize = 8;

/// `speed_law` with its size keys `law_degree` (Bernstein, B-spline) and `law_pieces`
/// (B-spline); a size key of a family that has no such size is refused.
pub(super) fn speed_law_keys(
    m: &Section,
    default: SpeedLawKind,
) -> Result<SpeedLawKind, SpecError> {
    use flatness_core::speed_law::{BSPLINE_DEGREES, MAX_BERNSTEIN_DEGREE, MAX_BSPLINE_PIECES};
    let name = m.choice(
        "speed_law",
        &["eq20", "eq36", "eq20-cone", "bernstein", "bspline"],
    )?;
    let refuse = |k: &str, what: &str| -> Result<(), SpecError> {
        if m.has(k) {
            Err(err(&m.key(k), what))
        } else {
            Ok(())
        }
    };
    match name {
        Some("bernstein") => {
            refuse("law_pieces", "applies only to speed_law = \"bspline\"")?;
            let degree = m
                .count("law_degree", 2, MAX_BERNSTEIN_DEGREE)?
                .unwrap_or(DEFAULT_BERNSTEIN_DEGREE);
            Ok(SpeedLawKind::Bernstein { degree })
        }
        Some("bspline") => {
            let degree = m
                .count(
                    "law_degree",
                    *BSPLINE_DEGREES.start(),
                    *BSPLINE_DEGREES.end(),
                )?
                .unwrap_or(DEFAULT_BSPLINE_DEGREE);
            let pieces = m
                .count("law_pieces", 1, MAX_BSPLINE_PIECES)?
                .unwrap_or(DEFAULT_BSPLINE_PIECES);
            Ok(SpeedLawKind::BSpline { degree, pieces })
        }
        other => {
            let what = "applies only to speed_law = \"bernstein\" or \"bspline\"";
            refuse("law_degree", what)?;
            refuse("law_pieces", what)?;
            match other {
                Some(s) => {
                    SpeedLawKind::parse(s).ok_or_else(|| err(&m.key("speed_law"), "unknown"))
                }
                None => Ok(default),
            }
        }
    }
}

/// The IDVD keys of `[method]`.
fn slew_settings(m: &Section, man: &Maneuver) -> Result<SlewSettings, SpecError> {
    let k = planner_keys(
        m,
        MAX_ORDER,
        NearOptimal {
            order: 9,
            speed_law: PRESET_LAW,
        },
    )?;
    // (the slew varies the body-rate derivatives 1..k-1 at both ends, order 2k + 1)
    check_law_size(m, k.order, 6 * ((k.order - 1) / 2 - 1), k.plan.speed_law)?;
    let pins = pins(m, k.order, man)?;
    let p = k.plan;
    Ok(SlewSettings {
        order: k.order,
        points: p.points,
        speed_law: p.speed_law,
        feasibility: p.feasibility,
        starts: p.starts,
        polish: p.polish,
        seed: p.seed,
        objective: p.objective,
        pins,
        ..SlewSettings::default()
    })
}

/// The `[[method.pin]]` tables.
fn pins(m: &Section, order: usize, man: &Maneuver) -> Result<Vec<Pin>, SpecError> {
    let k = (order - 1) / 2;
    let mut pins: Vec<Pin> = Vec::new();
    for (i, p) in m.sections("pin", PIN_KEYS)?.iter().enumerate() {
        let key = format!("method.pin[{i}]");
        if k < 2 {
            return Err(err(
                &key,
                format!(
                    "order {order} varies no boundary derivative (order 2k + 1 varies the body-rate \
                     derivatives 1..=k-1 at each end): pins need order 5 or more"
                ),
            ));
        }
        let at_end = match p.choice("at", &["start", "end"])? {
            Some(a) => a == "end",
            None => {
                return Err(err(
                    &p.key("at"),
                    "missing (required: \"start\" or \"end\")",
                ))
            }
        };
        let derivative = p
            .count("derivative", 1, k - 1)?
            .ok_or_else(|| err(&p.key("derivative"), "missing (required)"))?;
        let value = p.vector_req::<3>("value")?;
        if pins
            .iter()
            .any(|q| q.at_end == at_end && q.derivative == derivative)
        {
            return Err(err(
                &key,
                format!(
                    "derivative {derivative} at the {} is pinned twice",
                    if at_end { "end" } else { "start" }
                ),
            ));
        }
        if derivative == 1 {
            // a pinned angular acceleration fixes the boundary torque (Eq. 1)
            let w = if at_end { man.wf } else { man.w0 };
            let t = man.body.torque(w, value);
            if (0..3).any(|i| t[i] > man.bounds.max[i] || t[i] < man.bounds.min[i]) {
                return Err(err(
                    &p.key("value"),
                    format!(
                        "this angular acceleration needs the torque {} N m, outside the bounds",
                        short_list(&t)
                    ),
                ));
            }
        }
        pins.push(Pin {
            at_end,
            derivative,
            value,
        });
    }
    Ok(pins)
}

/// The defaults of the pseudospectral keys of `[method]`.
pub(super) struct PsDefaults {
    /// Collocation nodes.
    pub(super) nodes: usize,
    /// The coarse mesh for a given number of nodes.
    pub(super) coarse: fn(usize) -> Option<usize>,
    /// SQP iterations per stage.
    pub(super) max_iter: usize,
}

/// The slew's and the transfer's defaults: 100 nodes from a 25-node solve, 150 iterations.
const PS_DEFAULTS: PsDefaults = PsDefaults {
    nodes: 100,
    coarse: |nodes| (nodes > DEFAULT_COARSE).then_some(DEFAULT_COARSE),
    max_iter: 150,
};

/// The pseudospectral keys of `[method]`.
fn reference_settings(m: &Section) -> Result<ReferenceSettings, SpecError> {
    reference_settings_with(m, &PS_DEFAULTS)
}

/// The pseudospectral keys of `[method]` with the given defaults.
pub(super) fn reference_settings_with(
    m: &Section,
    d: &PsDefaults,
) -> Result<ReferenceSettings, SpecError> {
    let nodes = m.count("nodes", MIN_NODES, MAX_NODES)?.unwrap_or(d.nodes);
    let collocation = match m.choice("collocation", &["gauss", "radau"])? {
        Some("radau") => solvers::Collocation::Radau,
        _ => solvers::Collocation::Gauss,
    };
    let coarse_nodes = match m.count("coarse_nodes", 0, MAX_NODES)? {
        Some(0) => None,
        Some(c) if c < MIN_NODES || c >= nodes => {
            return Err(err(
                &m.key("coarse_nodes"),
                format!(
                    "must be 0 (no continuation) or {MIN_NODES}..{} (below method.nodes), got {c}",
                    nodes - 1
                ),
            ))
        }
        Some(c) => Some(c),
        None => (d.coarse)(nodes),
    };
    let max_iter = m.count("max_iter", 1, MAX_ITER)?.unwrap_or(d.max_iter);
    Ok(ReferenceSettings {
        collocation,
        nodes,
        coarse_nodes,
        sqp: solvers::SparseSqpSettings::default().max_iter(max_iter),
        ..Default::default()
    })
}

/// Range of the translation's magnitudes the numerics are tested on: masses (kg) and force
/// bounds (N).
pub const TRANSLATION_MAGNITUDE: (f64, f64) = (1e-9, 1e9);
/// Largest position and velocity component (m, m/s).
pub const MAX_STATE: f64 = 1e9;
/// Range of the transfer's time scale `2 sqrt(d / a) + (|v0| + |vf|) / a`, s.
pub const TIME_SCALE: (f64, f64) = (1e-4, 1e7);
/// Largest mean motion, rad/s.
pub const MAX_MEAN_MOTION: f64 = 1.0;

/// `mass` (kg) and the per-axis `force_max` (N) of a vehicle's section, within
/// [`TRANSLATION_MAGNITUDE`].
pub(super) fn mass_and_force(v: &Section) -> Result<(f64, [f64; 3]), SpecError> {
    let (lo, hi) = TRANSLATION_MAGNITUDE;
    let mass = v.number_req("mass")?;
    if !(lo..=hi).contains(&mass) {
        return Err(err(
            &v.key("mass"),
            format!(
                "must lie in {}..{} kg, got {}",
                short(lo),
                short(hi),
                short(mass)
            ),
        ));
    }
    let force_max = v.vector_req::<3>("force_max")?;
    if force_max.iter().any(|f| !(lo..=hi).contains(f)) {
        return Err(err(
            &v.key("force_max"),
            format!(
                "each bound must lie in {}..{} N, got {}",
                short(lo),
                short(hi),
                short_list(&force_max)
            ),
        ));
    }
    Ok((mass, force_max))
}

/// The `model = "translation"` spec.
fn translation_spec(top: &Section) -> Result<TranslationSpec, SpecError> {
    let v = top.section_req("vehicle", VEHICLE_KEYS)?;
    let (mass, force_max) = mass_and_force(&v)?;
    let (lo, hi) = TRANSLATION_MAGNITUDE;
    let force_norm_max = v.number("force_norm_max")?;
    if let Some(n) = force_norm_max {
        if !(lo..=hi).contains(&n) {
            return Err(err(
                &v.key("force_norm_max"),
                format!(
                    "must lie in {}..{} N, got {}",
                    short(lo),
                    short(hi),
                    short(n)
                ),
            ));
        }
    }
    let d = top.section_req("dynamics", DYNAMICS_KEYS)?;
    let kind = d
        .choice("kind", &["cw", "double-integrator"])?
        .ok_or_else(|| {
            err(
                &d.key("kind"),
                "missing (required: \"cw\" or \"double-integrator\")",
            )
        })?;
    let dynamics = if kind == "cw" {
        let n = d.number("mean_motion")?.ok_or_else(|| {
            err(
                &d.key("mean_motion"),
                "missing: kind = \"cw\" needs the orbit's mean motion (rad/s)",
            )
        })?;
        if !(0.0..=MAX_MEAN_MOTION).contains(&n) {
            return Err(err(
                &d.key("mean_motion"),
                format!(
                    "must lie in 0..={} rad/s, got {}",
                    short(MAX_MEAN_MOTION),
                    short(n)
                ),
            ));
        }
        Dynamics::ClohessyWiltshire { mean_motion: n }
    } else {
        if d.has("mean_motion") {
            return Err(err(&d.key("mean_motion"), "applies only to kind = \"cw\""));
        }
        Dynamics::DoubleIntegrator
    };
    let b = top.section_req("boundary", TRANSLATION_BOUNDARY_KEYS)?;
    let state = |k: &str, required: bool| -> Result<[f64; 3], SpecError> {
        let v = if required {
            Some(b.vector_req::<3>(k)?)
        } else {
            b.vector::<3>(k)?
        };
        let v = v.unwrap_or([0.0; 3]);
        if v.iter().any(|x| x.abs() > MAX_STATE) {
            return Err(err(
                &b.key(k),
                format!(
                    "components above {} are not supported, got {}",
                    short(MAX_STATE),
                    short_list(&v)
                ),
            ));
        }
        Ok(v)
    };
    let (r0, v0, rf, vf) = (
        state("r0", true)?,
        state("v0", false)?,
        state("rf", true)?,
        state("vf", false)?,
    );
    let keep_out = match top.section("keep_out", KEEP_OUT_KEYS)? {
        Some(k) => {
            let center = k.vector_req::<3>("center")?;
            let radius = k.number_req("radius")?;
            if !(radius > 0.0 && radius <= MAX_STATE) {
                return Err(err(
                    &k.key("radius"),
                    format!("must be positive, got {}", short(radius)),
                ));
            }
            // (a sphere this much smaller than the transfer is below what the slacks resolve:
            // its squared radius is lost in the squared distances' round-off)
            let length = (0..3).map(|i| (rf[i] - r0[i]).powi(2)).sum::<f64>().sqrt();
            if radius < MIN_KEEP_OUT_RATIO * length {
                return Err(err(
                    &k.key("radius"),
                    format!(
                        "{} m is below {} of the transfer's length ({} m): too small to plan around; leave the sphere out",
                        short(radius),
                        short(MIN_KEEP_OUT_RATIO),
                        short(length)
                    ),
                ));
            }
            for (name, r) in [("r0", r0), ("rf", rf)] {
                let dist = ((r[0] - center[0]).powi(2)
                    + (r[1] - center[1]).powi(2)
                    + (r[2] - center[2]).powi(2))
                .sqrt();
                if dist <= radius {
                    return Err(err(
                        &format!("boundary.{name}"),
                        format!(
                            "lies inside the keep-out sphere ({} m from its centre, radius {})",
                            short(dist),
                            short(radius)
                        ),
                    ));
                }
            }
            Some(KeepOut { center, radius })
        }
        None => None,
    };
    let transfer = Transfer {
        mass,
        force_max,
        force_norm_max,
        dynamics,
        r0,
        v0,
        rf,
        vf,
        keep_out,
    };
    if let Err(e) = transfer.validate() {
        return Err(err("boundary", e));
    }
    // the time scale the planner works on
    let a = transfer.accel_scale();
    let speed = |v: [f64; 3]| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    let dist = speed([rf[0] - r0[0], rf[1] - r0[1], rf[2] - r0[2]]);
    let t = 2.0 * (dist / a).sqrt() + (speed(v0) + speed(vf)) / a;
    if !(TIME_SCALE.0..=TIME_SCALE.1).contains(&t) {
        // too short a transfer is about its end states (the force bounds are range-checked)
        return Err(err(
            if t < TIME_SCALE.0 {
                "boundary.rf"
            } else {
                "vehicle.force_max"
            },
            format!(
                "with these bounds, mass and end states the transfer takes about {} s; {}..{} s is supported (check the units)",
                short(t),
                short(TIME_SCALE.0),
                short(TIME_SCALE.1)
            ),
        ));
    }
    let empty = toml::Table::new();
    let ps_keys = ["nodes", "collocation", "coarse_nodes", "max_iter"];
    let keys: Vec<&str> = ["name"]
        .iter()
        .chain(IDVD_KEYS)
        .chain(&ps_keys)
        .copied()
        .collect();
    let m = match top.section("method", &keys)? {
        Some(s) => s,
        None => Section::new("method", &empty, &keys)?,
    };
    let name = m
        .choice("name", &["idvd", "pseudospectral"])?
        .unwrap_or("idvd");
    let reference = if name == "pseudospectral" {
        let r = reference_settings(&m)?;
        Some(translation::reference::ReferenceSettings {
            collocation: r.collocation,
            nodes: r.nodes,
            coarse_nodes: r.coarse_nodes,
            sqp: r.sqp,
            ..Default::default()
        })
    } else {
        let mut applies = vec!["name"];
        applies.extend(IDVD_KEYS);
        let all: Vec<&str> = keys.clone();
        not_applicable(&m, "idvd", &all, &applies)?;
        None
    };
    if reference.is_some() && m.has("objective") {
        return Err(err(
            &m.key("objective"),
            "does not apply to name = \"pseudospectral\" (the reference minimises t_f)",
        ));
    }
    if m.has("pin") {
        return Err(err(
            &m.key("pin"),
            "does not apply to model = \"translation\": pin the boundary accelerations with boundary.a0 and boundary.af",
        ));
    }
    let k = planner_keys(
        &m,
        TRANSLATION_MAX_ORDER,
        NearOptimal {
            order: 7,
            speed_law: PRESET_LAW,
        },
    )?;
    // (the position's derivatives 2..k at both ends, order 2k + 1)
    check_law_size(&m, k.order, 6 * ((k.order - 1) / 2 - 1), k.plan.speed_law)?;
    let problem = TransferProblem::new(&transfer, k.order).map_err(|e| err("method.order", e))?;
    let mut plan = k.plan;
    for (key, at_end) in [("a0", false), ("af", true)] {
        if let Some(a) = b.vector::<3>(key)? {
            if problem.orders_per_end() == 0 {
                return Err(err(
                    &b.key(key),
                    "order 3 matches position and velocity only: a pinned acceleration needs order 5 or more",
                ));
            }
            // a pinned acceleration fixes the boundary force, F = m (a - drift(r, v)): it
            // must be within the bounds, or no plan can exist
            let (r, v) = if at_end { (rf, vf) } else { (r0, v0) };
            let drift = transfer
                .dynamics
                .drift(&nalgebra::Vector3::from(r), &nalgebra::Vector3::from(v));
            let f: [f64; 3] = std::array::from_fn(|i| transfer.mass * (a[i] - drift[i]));
            let norm = f.iter().map(|x| x * x).sum::<f64>().sqrt();
            if (0..3).any(|i| f[i].abs() > transfer.force_max[i])
                || transfer.force_norm_max.is_some_and(|m| norm > m)
            {
                return Err(err(
                    &b.key(key),
                    format!(
                        "this acceleration needs the force {} N, outside the force bounds",
                        short_list(&f)
                    ),
                ));
            }
            for (i, ai) in a.iter().enumerate() {
                plan.pins.push((problem.boundary_index(at_end, 2, i), *ai));
            }
        }
    }
    Ok(TranslationSpec {
        transfer,
        settings: TransferSettings {
            order: k.order,
            plan,
        },
        reference,
    })
}

/// Highest order of the translation's curves (the planner's 48 free variables).
pub const TRANSLATION_MAX_ORDER: usize = MAX_ORDER;

/// Smallest keep-out radius of a transfer, relative to the distance from `r0` to `rf`.
pub const MIN_KEEP_OUT_RATIO: f64 = 1e-6;

const DEFAULT_COARSE: usize = 25;

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str = r#"
[body]
inertia = [3.0, 1.0, 2.0]
torque_max = [1.0, 1.0, 1.0]
[boundary]
q0 = [0.0, 0.0, 0.0, 1.0]
qf = [0.0, 0.0, 1.0, 0.0]
[method]
name = "idvd"
order = 7
points = 50
speed_law = "eq36"
feasibility = "points"
"#;

    fn settings(text: &str) -> SlewSettings {
        match Spec::parse(text).unwrap() {
            Spec::Attitude(a) => match a.method {
                AttitudeMethod::Idvd(s) => s,
                other => panic!("{other:?}"),
            },
            other => panic!("{other:?}"),
        }
    }

    fn key_of(text: &str) -> String {
        Spec::parse(text).unwrap_err().key
    }

    #[test]
    fn parses_and_validates() {
        let set = settings(GOOD);
        assert_eq!(
            (set.order, set.points, set.speed_law, set.feasibility),
            (7, 50, SpeedLawKind::Eq36, Feasibility::Points)
        );
        assert_eq!((set.starts, set.polish), (4, 4));
        let more = settings(&GOOD.replace("points = 50", "points = 50\nstarts = 16\npolish = 16"));
        assert_eq!((more.starts, more.polish), (16, 16));
        // fewer starts than the default polish: every start is polished
        let two = settings(&GOOD.replace("points = 50", "points = 50\nstarts = 2"));
        assert_eq!((two.starts, two.polish), (2, 2));
        // the near-optimal preset picks order and law; explicit keys override it
        let near = |edit: &dyn Fn(&str) -> String| {
            let set = settings(&edit(
                &GOOD.replace("points = 50", "points = 50\npreset = \"near-optimal\""),
            ));
            (set.order, set.speed_law)
        };
        let strip = |t: &str| {
            t.replace("order = 7\n", "")
                .replace("speed_law = \"eq36\"\n", "")
        };
        assert_eq!(near(&|t| strip(t)), (9, PRESET_LAW));
        assert_eq!(
            near(&|t| t.replace("speed_law = \"eq36\"\n", "")),
            (7, PRESET_LAW)
        );
        assert_eq!(
            near(&|t| strip(t).replace("preset", "order = 11\npreset")),
            (11, PRESET_LAW)
        );
        assert_eq!(near(&|t| t.to_string()), (7, SpeedLawKind::Eq36));
        let fast = settings(&strip(GOOD).replace("points = 50", "points = 50\npreset = \"fast\""));
        assert_eq!((fast.order, fast.speed_law), (5, SpeedLawKind::Eq20));
        // the richer laws and their sizes (defaults: degree 6; degree 3 on 8 pieces)
        let law = |to: &str| settings(&GOOD.replace("\"eq36\"", to)).speed_law;
        assert_eq!(law("\"bernstein\""), SpeedLawKind::Bernstein { degree: 6 });
        assert_eq!(
            law("\"bernstein\"\nlaw_degree = 9"),
            SpeedLawKind::Bernstein { degree: 9 }
        );
        assert_eq!(
            law("\"bspline\""),
            SpeedLawKind::BSpline {
                degree: 3,
                pieces: 8
            }
        );
        assert_eq!(
            law("\"bspline\"\nlaw_degree = 2\nlaw_pieces = 5"),
            SpeedLawKind::BSpline {
                degree: 2,
                pieces: 5
            }
        );
    }

    #[test]
    fn errors_name_the_key() {
        let cases = [
            ("points = 50", "points = 50\nbogus = 1", "method.bogus"),
            (
                "[0.0, 0.0, 1.0, 0.0]",
                "[0.0, 0.0, 1.0, 0.5]",
                "boundary.qf",
            ),
            ("[3.0, 1.0, 2.0]", "[3.0, -1.0, 2.0]", "body.inertia"),
            (
                "torque_max = [1.0, 1.0, 1.0]",
                "torque_max = [1.0, 0.0, 1.0]",
                "body.torque_max",
            ),
            ("order = 7", "order = 6", "method.order"),
            ("order = 7", "order = 51", "method.order"),
            ("\"eq36\"", "\"eq99\"", "method.speed_law"),
            (
                "points = 50",
                "points = 50\npreset = \"slow\"",
                "method.preset",
            ),
            (
                "\"eq36\"",
                "\"bernstein\"\nlaw_degree = 13",
                "method.law_degree",
            ),
            (
                "\"eq36\"",
                "\"bernstein\"\nlaw_degree = 1",
                "method.law_degree",
            ),
            (
                "\"eq36\"",
                "\"bernstein\"\nlaw_pieces = 4",
                "method.law_pieces",
            ),
            (
                "\"eq36\"",
                "\"bspline\"\nlaw_degree = 4",
                "method.law_degree",
            ),
            (
                "\"eq36\"",
                "\"bspline\"\nlaw_pieces = 0",
                "method.law_pieces",
            ),
            (
                "\"eq36\"",
                "\"bspline\"\nlaw_pieces = 33",
                "method.law_pieces",
            ),
            (
                "\"eq36\"",
                "\"bspline\"\nlaw_pieces = 4.0",
                "method.law_pieces",
            ),
            ("\"eq36\"", "\"eq36\"\nlaw_degree = 3", "method.law_degree"),
            ("\"eq36\"", "\"eq20\"\nlaw_pieces = 3", "method.law_pieces"),
            (
                "order = 7\npoints = 50\nspeed_law = \"eq36\"",
                "order = 13\npoints = 50\nspeed_law = \"bspline\"\nlaw_pieces = 32",
                "method.law_pieces",
            ),
            ("points = 50", "points = 50\npolish = 0", "method.polish"),
        ];
        for (from, to, key) in cases {
            assert_eq!(key_of(&GOOD.replace(from, to)), key, "{to}");
        }
        assert!(key_of("[body]\ninertia = 3\n").starts_with("body"));
        assert!(key_of("not toml").starts_with("spec"));
    }
}
