//! The test maneuvers of the paper's Tables 2-6 and the values it prints for them.
use attitude::slew::Maneuver;
use attitude::{RigidBody, TorqueBounds};

/// One of the paper's test maneuvers.
#[derive(Debug, Clone, Copy)]
pub struct PaperCase {
    /// Table number.
    pub table: usize,
    /// 1 (`I = diag(1,1,1)`) or 2 (`diag(3,1,2)`).
    pub case: usize,
    /// Slew angle about z, degrees.
    pub angle_deg: f64,
    /// Nonzero boundary rates (Table 6: `w0 = -wf = 0.1 [1,1,1]`).
    pub rates: bool,
    /// Paper's eigenaxis `t_f` (not in Table 6).
    pub eigenaxis: Option<f64>,
    /// Paper's IDVD rows `(order, points, t_f, time_s)`.
    pub idvd: [(usize, usize, f64, f64); 6],
    /// Paper's GPOPS rows `(nodes, time_s, t_f)`.
    pub gpops: [(usize, f64, f64); 3],
}

/// Bilimoria and Wie's optimum for Table 2 (Case 1, 180 deg), as quoted by the paper.
pub const BILIMORIA_WIE: f64 = 3.2431;

/// Tables 2-6 of the paper (reference values as printed).
pub const PAPER: [PaperCase; 5] = [
    PaperCase {
        table: 2,
        case: 1,
        angle_deg: 180.0,
        rates: false,
        eigenaxis: Some(3.5449),
        idvd: [
            (5, 25, 3.4289, 3.7),
            (5, 50, 3.4373, 4.8),
            (5, 100, 3.4382, 10.0),
            (7, 25, 3.3756, 44.0),
            (7, 50, 3.3769, 69.8),
            (7, 100, 3.3776, 121.2),
        ],
        gpops: [
            (25, 15.5, 3.2573),
            (50, 200.5, 3.2859),
            (100, 5962.8, 3.2430),
        ],
    },
    PaperCase {
        table: 3,
        case: 2,
        angle_deg: 180.0,
        rates: false,
        eigenaxis: Some(5.0133),
        idvd: [
            (5, 25, 4.7857, 4.8),
            (5, 50, 4.7861, 7.6),
            (5, 100, 4.7864, 9.5),
            (7, 25, 4.6768, 24.3),
            (7, 50, 4.6846, 41.2),
            (7, 100, 4.6869, 80.4),
        ],
        gpops: [
            (25, 22.2, 4.4609),
            (50, 520.1, 4.4499),
            (100, 1893.9, 4.4528),
        ],
    },
    PaperCase {
        table: 4,
        case: 1,
        angle_deg: 90.0,
        rates: false,
        eigenaxis: Some(2.5066),
        idvd: [
            (5, 25, 2.5654, 5.8),
            (5, 50, 2.5666, 7.2),
            (5, 100, 2.5671, 9.4),
            (7, 25, 2.5043, 39.7),
            (7, 50, 2.5058, 58.9),
            (7, 100, 2.5058, 77.3),
        ],
        gpops: [
            (25, 20.7, 2.4336),
            (50, 120.0, 2.4332),
            (100, 236.2, 2.4296),
        ],
    },
    PaperCase {
        table: 5,
        case: 2,
        angle_deg: 90.0,
        rates: false,
        eigenaxis: Some(3.5449),
        idvd: [
            (5, 25, 3.6277, 5.9),
            (5, 50, 3.6307, 9.8),
            (5, 100, 3.6316, 17.3),
            (7, 25, 3.5373, 41.5),
            (7, 50, 3.5389, 80.4),
            (7, 100, 3.5394, 158.8),
        ],
        gpops: [
            (25, 17.4, 3.4450),
            (50, 166.0, 3.4408),
            (100, 1432.1, 3.4430),
        ],
    },
    PaperCase {
        table: 6,
        case: 1,
        angle_deg: 90.0,
        rates: true,
        eigenaxis: None,
        idvd: [
            (5, 25, 2.5437, 5.9),
            (5, 50, 2.5450, 5.6),
            (5, 100, 2.5451, 6.1),
            (7, 25, 2.4885, 27.9),
            (7, 50, 2.4895, 41.5),
            (7, 100, 2.4896, 90.6),
        ],
        gpops: [
            (25, 48.3, 2.4028),
            (50, 333.9, 2.4016),
            (100, 1182.6, 2.4011),
        ],
    },
];

impl PaperCase {
    /// The maneuver of this case.
    pub fn maneuver(&self) -> Maneuver {
        let inertia = if self.case == 1 {
            [1.0, 1.0, 1.0]
        } else {
            [3.0, 1.0, 2.0]
        };
        let h = self.angle_deg.to_radians() / 2.0;
        let w = if self.rates { 0.1 } else { 0.0 };
        Maneuver::new(
            RigidBody::principal(inertia).expect("paper inertia"),
            TorqueBounds::symmetric([1.0; 3]).expect("paper bounds"),
            [0.0, 0.0, 0.0, 1.0],
            [0.0, 0.0, h.sin(), h.cos()],
            [w; 3],
            [-w; 3],
        )
        .expect("paper maneuver")
    }
}
