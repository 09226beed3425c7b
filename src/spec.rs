//! The `idvd solve` maneuver specification (TOML), validated key by key.
use attitude::slew::{Feasibility, Maneuver, Pin, SlewSettings};
use attitude::{RigidBody, TorqueBounds};
use flatness_core::SpeedLawKind;
use serde::Deserialize;
use std::fmt;

/// A spec error that names the offending key.
#[derive(Debug, Clone, PartialEq)]
pub struct SpecError {
    /// Dotted key (`boundary.q0`), or `spec` for a syntax error.
    pub key: String,
    /// What is wrong.
    pub message: String,
}

impl fmt::Display for SpecError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.key, self.message)
    }
}

impl std::error::Error for SpecError {}

fn err(key: &str, message: impl fmt::Display) -> SpecError {
    SpecError {
        key: key.into(),
        message: message.to_string(),
    }
}

/// The whole file.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Spec {
    /// `[body]`.
    pub body: BodySpec,
    /// `[boundary]`.
    pub boundary: BoundarySpec,
    /// `[method]` (defaults: IDVD, order 5, 100 points, Eq. 20, continuous).
    #[serde(default)]
    pub method: MethodSpec,
}

/// `[body]`: inertia and torque bounds.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BodySpec {
    /// Principal moments `[Ixx, Iyy, Izz]` or a full symmetric 3x3 matrix.
    pub inertia: InertiaSpec,
    /// Upper torque bounds; `|T_i| <= torque_max_i` unless `torque_min` is given.
    pub torque_max: [f64; 3],
    /// Lower torque bounds (negative), default `-torque_max`.
    pub torque_min: Option<[f64; 3]>,
}

/// Principal moments or a full matrix.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(untagged)]
pub enum InertiaSpec {
    /// `[Ixx, Iyy, Izz]`.
    Principal([f64; 3]),
    /// Full symmetric matrix, rows.
    Full([[f64; 3]; 3]),
}

/// `[boundary]`: attitudes (scalar last) and body rates (rad/s).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoundarySpec {
    /// Start attitude `[q1, q2, q3, q4]`.
    pub q0: [f64; 4],
    /// Final attitude.
    pub qf: [f64; 4],
    /// Start body rate (default 0).
    #[serde(default)]
    pub w0: [f64; 3],
    /// Final body rate (default 0).
    #[serde(default)]
    pub wf: [f64; 3],
}

/// Which planner.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum MethodName {
    /// Inverse dynamics in the virtual domain.
    Idvd,
    /// Rest-to-rest bang-bang eigenaxis slew.
    Eigenaxis,
    /// The true minimum-time slew by the Gauss pseudospectral method (the paper's GPOPS).
    Pseudospectral,
}

/// A pinned boundary derivative in the spec.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PinSpec {
    /// `"start"` or `"end"`.
    pub at: String,
    /// 1 = angular acceleration, 2 = jerk, ...
    pub derivative: usize,
    /// The value, body axes.
    pub value: [f64; 3],
}

/// `[method]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MethodSpec {
    /// `"idvd"` or `"eigenaxis"`.
    #[serde(default = "d_name")]
    pub name: MethodName,
    /// Bezier order (odd).
    #[serde(default = "d_order")]
    pub order: usize,
    /// Evaluation points.
    #[serde(default = "d_points")]
    pub points: usize,
    /// `"eq20"`, `"eq36"` or `"eq20-cone"`.
    #[serde(default = "d_law")]
    pub speed_law: String,
    /// `"continuous"` or `"points"`.
    #[serde(default = "d_feas")]
    pub feasibility: String,
    /// Starts of the multi-start.
    #[serde(default = "d_starts")]
    pub starts: usize,
    /// Explored starts continued to convergence.
    #[serde(default = "d_polish")]
    pub polish: usize,
    /// Seed of the symmetry-breaking starts.
    #[serde(default = "d_seed")]
    pub seed: u64,
    /// Pinned boundary derivatives (`[[method.pin]]` tables).
    #[serde(default)]
    pub pin: Vec<PinSpec>,
    /// Pseudospectral: collocation nodes.
    #[serde(default = "d_nodes")]
    pub nodes: usize,
    /// Pseudospectral: `"gauss"` (LG, GPOPS) or `"radau"` (LGR).
    #[serde(default = "d_collocation")]
    pub collocation: String,
    /// Pseudospectral: initial guess, `"idvd"` (the IDVD solution of this spec) or
    /// `"eigenaxis"` (perturbed off its symmetric KKT point).
    #[serde(default = "d_start")]
    pub start: String,
    /// Pseudospectral: nodes of the coarse solve that starts the fine one (0: none).
    #[serde(default = "d_coarse")]
    pub coarse_nodes: usize,
    /// Pseudospectral: SQP iteration limit.
    #[serde(default = "d_max_iter")]
    pub max_iter: usize,
}

fn d_name() -> MethodName {
    MethodName::Idvd
}
fn d_order() -> usize {
    5
}
fn d_points() -> usize {
    100
}
fn d_law() -> String {
    "eq20".into()
}
fn d_feas() -> String {
    "continuous".into()
}
fn d_starts() -> usize {
    4
}
fn d_polish() -> usize {
    4
}
fn d_seed() -> u64 {
    1
}
fn d_nodes() -> usize {
    100
}
fn d_collocation() -> String {
    "gauss".into()
}
fn d_start() -> String {
    "idvd".into()
}
fn d_coarse() -> usize {
    25
}
fn d_max_iter() -> usize {
    150
}

impl Default for MethodSpec {
    fn default() -> Self {
        Self {
            name: d_name(),
            order: d_order(),
            points: d_points(),
            speed_law: d_law(),
            feasibility: d_feas(),
            starts: d_starts(),
            polish: d_polish(),
            seed: d_seed(),
            pin: vec![],
            nodes: d_nodes(),
            collocation: d_collocation(),
            start: d_start(),
            coarse_nodes: d_coarse(),
            max_iter: d_max_iter(),
        }
    }
}

impl Spec {
    /// Parse TOML text (unknown keys are errors).
    pub fn parse(text: &str) -> Result<Self, SpecError> {
        toml::from_str(text).map_err(|e| {
            let msg = e.message().to_string();
            let key = match e.span() {
                Some(span) => {
                    let line = text[..span.start.min(text.len())].lines().count().max(1);
                    format!("spec (line {line})")
                }
                None => "spec".into(),
            };
            err(&key, msg)
        })
    }

    /// The validated maneuver.
    pub fn maneuver(&self) -> Result<Maneuver, SpecError> {
        let body = match self.body.inertia {
            InertiaSpec::Principal(d) => RigidBody::principal(d),
            InertiaSpec::Full(m) => RigidBody::new(m),
        }
        .map_err(|e| err("body.inertia", e))?;
        let tmax = self.body.torque_max;
        if tmax.iter().any(|v| !v.is_finite() || *v <= 0.0) {
            return Err(err(
                "body.torque_max",
                format!("must be finite and positive, got {tmax:?}"),
            ));
        }
        let tmin = self.body.torque_min.unwrap_or(tmax.map(|v| -v));
        let bounds = TorqueBounds::new(tmin, tmax).map_err(|e| err("body.torque_min", e))?;
        let b = &self.boundary;
        attitude::Quat::unit(b.q0, "q0").map_err(|e| err("boundary.q0", e))?;
        attitude::Quat::unit(b.qf, "qf").map_err(|e| err("boundary.qf", e))?;
        if b.w0.iter().any(|v| !v.is_finite()) {
            return Err(err("boundary.w0", "body rate must be finite"));
        }
        if b.wf.iter().any(|v| !v.is_finite()) {
            return Err(err("boundary.wf", "body rate must be finite"));
        }
        Maneuver::new(body, bounds, b.q0, b.qf, b.w0, b.wf).map_err(|e| err("boundary", e))
    }

    /// The validated pseudospectral settings and the initial guess name.
    pub fn reference_settings(
        &self,
    ) -> Result<(attitude::time_optimal::ReferenceSettings, String), SpecError> {
        let m = &self.method;
        if m.nodes < 4 || m.nodes > 400 {
            return Err(err(
                "method.nodes",
                format!("need 4..=400 collocation nodes, got {}", m.nodes),
            ));
        }
        let collocation = match m.collocation.as_str() {
            "gauss" => solvers::Collocation::Gauss,
            "radau" => solvers::Collocation::Radau,
            other => {
                return Err(err(
                    "method.collocation",
                    format!("unknown value {other:?} (gauss, radau)"),
                ))
            }
        };
        if !matches!(m.start.as_str(), "idvd" | "eigenaxis") {
            return Err(err(
                "method.start",
                format!("unknown value {:?} (idvd, eigenaxis)", m.start),
            ));
        }
        if m.max_iter == 0 {
            return Err(err("method.max_iter", "need at least 1"));
        }
        let coarse = (m.coarse_nodes >= 4 && m.coarse_nodes < m.nodes).then_some(m.coarse_nodes);
        Ok((
            attitude::time_optimal::ReferenceSettings {
                collocation,
                nodes: m.nodes,
                coarse_nodes: coarse,
                sqp: solvers::SparseSqpSettings::default().max_iter(m.max_iter),
                ..Default::default()
            },
            m.start.clone(),
        ))
    }

    /// The validated planner settings.
    pub fn settings(&self) -> Result<SlewSettings, SpecError> {
        let m = &self.method;
        if m.order < 3 || m.order % 2 == 0 {
            return Err(err(
                "method.order",
                format!("must be odd and at least 3, got {}", m.order),
            ));
        }
        if m.points < 2 {
            return Err(err(
                "method.points",
                format!("need at least 2, got {}", m.points),
            ));
        }
        if m.starts == 0 {
            return Err(err("method.starts", "need at least 1"));
        }
        if m.polish == 0 {
            return Err(err("method.polish", "need at least 1"));
        }
        let speed_law = SpeedLawKind::parse(&m.speed_law).ok_or_else(|| {
            err(
                "method.speed_law",
                format!(
                    "unknown speed law {:?} (eq20, eq36, eq20-cone)",
                    m.speed_law
                ),
            )
        })?;
        let feasibility = match m.feasibility.as_str() {
            "continuous" => Feasibility::Continuous,
            "points" => Feasibility::Points,
            other => {
                return Err(err(
                    "method.feasibility",
                    format!("unknown value {other:?} (continuous, points)"),
                ))
            }
        };
        let k = (m.order - 1) / 2;
        let mut pins = Vec::new();
        for (i, p) in m.pin.iter().enumerate() {
            let key = format!("method.pin[{i}]");
            let at_end = match p.at.as_str() {
                "start" => false,
                "end" => true,
                other => {
                    return Err(err(
                        &format!("{key}.at"),
                        format!("must be \"start\" or \"end\", got {other:?}"),
                    ))
                }
            };
            if p.derivative == 0 || p.derivative >= k {
                return Err(err(
                    &format!("{key}.derivative"),
                    format!(
                        "order {} varies derivatives 1..={} of the body rate",
                        m.order,
                        k - 1
                    ),
                ));
            }
            if p.value.iter().any(|v| !v.is_finite()) {
                return Err(err(&format!("{key}.value"), "must be finite"));
            }
            pins.push(Pin {
                at_end,
                derivative: p.derivative,
                value: p.value,
            });
        }
        Ok(SlewSettings {
            order: m.order,
            points: m.points,
            speed_law,
            feasibility,
            starts: m.starts,
            polish: m.polish,
            seed: m.seed,
            pins,
            ..SlewSettings::default()
        })
    }
}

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

    #[test]
    fn parses_and_validates() {
        let s = Spec::parse(GOOD).unwrap();
        let set = s.settings().unwrap();
        assert_eq!(
            (set.order, set.points, set.speed_law, set.feasibility),
            (7, 50, SpeedLawKind::Eq36, Feasibility::Points)
        );
        assert_eq!((set.starts, set.polish), (4, 4));
        let more =
            Spec::parse(&GOOD.replace("points = 50", "points = 50\nstarts = 16\npolish = 16"))
                .unwrap()
                .settings()
                .unwrap();
        assert_eq!((more.starts, more.polish), (16, 16));
        assert!(s.maneuver().is_ok());
    }

    #[test]
    fn errors_name_the_key() {
        let e = Spec::parse(&GOOD.replace("points = 50", "points = 50\nbogus = 1")).unwrap_err();
        assert!(e.message.contains("bogus"), "{e}");
        let e = Spec::parse(&GOOD.replace("[0.0, 0.0, 1.0, 0.0]", "[0.0, 0.0, 1.0, 0.5]"))
            .unwrap()
            .maneuver()
            .unwrap_err();
        assert_eq!(e.key, "boundary.qf");
        let e = Spec::parse(&GOOD.replace("[3.0, 1.0, 2.0]", "[3.0, -1.0, 2.0]"))
            .unwrap()
            .maneuver()
            .unwrap_err();
        assert_eq!(e.key, "body.inertia");
        let e = Spec::parse(&GOOD.replace(
            "torque_max = [1.0, 1.0, 1.0]",
            "torque_max = [1.0, 0.0, 1.0]",
        ))
        .unwrap()
        .maneuver()
        .unwrap_err();
        assert_eq!(e.key, "body.torque_max");
        let e = Spec::parse(&GOOD.replace("order = 7", "order = 6"))
            .unwrap()
            .settings()
            .unwrap_err();
        assert_eq!(e.key, "method.order");
        let e = Spec::parse(&GOOD.replace("\"eq36\"", "\"eq99\""))
            .unwrap()
            .settings()
            .unwrap_err();
        assert_eq!(e.key, "method.speed_law");
        let e = Spec::parse(&GOOD.replace("points = 50", "points = 50\npolish = 0"))
            .unwrap()
            .settings()
            .unwrap_err();
        assert_eq!(e.key, "method.polish");
        let e = Spec::parse("[body]\ninertia = 3\n").unwrap_err();
        assert!(e.key.starts_with("spec"));
    }
}
