//! Time histories of a trajectory as an SVG figure (`idvd solve --plot`, `idvd reproduce
//! --figures`).
//!
//! The state and control columns are grouped by quantity (the quaternion `q1..q4`, the body
//! rate `wx, wy, wz`, the torque `Tx, Ty, Tz`, ...), one panel each against time, with each
//! control's bounds drawn dashed in its colour; a last panel shows the speed law
//! `lambda(tau)`. The SVG backend writes text as SVG text elements, so no system font is
//! needed.
use super::spec::Spec;
use super::CliError;
use flatness_core::Trajectory;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

/// Samples of a figure unless `--samples` says otherwise.
pub const SAMPLES: usize = 1001;

/// Most samples a figure is drawn from: more than a screen shows, and a million-sample SVG
/// would be a hundred megabytes.
pub const MAX_SAMPLES: usize = 4001;

/// Check that a figure's path names an SVG file (the only format drawn), so that a `.png`
/// name never holds SVG text.
pub fn check_svg_path(flag: &str, p: &std::path::Path) -> Result<(), crate::cli::CliError> {
    let svg = p.extension().is_some_and(|e| e.eq_ignore_ascii_case("svg"));
    if svg || crate::cli::output::is_stdout(p) {
        Ok(())
    } else {
        Err(crate::cli::CliError::Usage(format!(
            "{flag} {}: figures are drawn as SVG; name the file *.svg",
            p.display()
        )))
    }
}

/// Pixel size of one panel.
const PANEL: (u32, u32) = (900, 240);

/// Bounds `lower <= u <= upper` of one control column, drawn as dashed lines.
#[derive(Debug, Clone, PartialEq)]
pub struct ControlBound {
    /// The column's name (`Tx`, `Fy`, ...).
    pub column: String,
    /// Lower bound.
    pub lower: f64,
    /// Upper bound.
    pub upper: f64,
}

/// Bounds `|u_i| <= max_i` of the columns `names`.
pub fn symmetric(names: &[&str], max: &[f64; 3]) -> Vec<ControlBound> {
    names
        .iter()
        .zip(max)
        .map(|(n, &m)| ControlBound {
            column: n.to_string(),
            lower: -m,
            upper: m,
        })
        .collect()
}

/// Bounds `min_i <= u_i <= max_i` of the columns `names`.
pub fn asymmetric(names: &[&str], min: &[f64; 3], max: &[f64; 3]) -> Vec<ControlBound> {
    names
        .iter()
        .zip(min.iter().zip(max))
        .map(|(n, (&lo, &hi))| ControlBound {
            column: n.to_string(),
            lower: lo,
            upper: hi,
        })
        .collect()
}

/// The control bounds of a spec's model, by CSV column.
pub fn control_bounds(spec: &Spec) -> Vec<ControlBound> {
    const TORQUE: [&str; 3] = ["Tx", "Ty", "Tz"];
    const FORCE: [&str; 3] = ["Fx", "Fy", "Fz"];
    match spec {
        Spec::Attitude(a) => {
            let b = &a.maneuver.bounds;
            asymmetric(&TORQUE, &b.min, &b.max)
        }
        Spec::Translation(t) => symmetric(&FORCE, &t.transfer.force_max),
        Spec::Docking(d) => {
            let b = &d.docking.torque_bounds;
            let mut v = symmetric(&FORCE, &d.docking.force_max);
            v.extend(asymmetric(&TORQUE, &b.min, &b.max));
            v
        }
    }
}

/// One series of a panel: a label and its values over the samples.
struct Series {
    label: String,
    values: Vec<f64>,
    bound: Option<(f64, f64)>,
}

/// A panel: a quantity and its components.
struct Panel {
    title: String,
    unit: String,
    series: Vec<Series>,
}

/// The quantity a column belongs to, the panel's title and the unit of its axis.
fn quantity(name: &str) -> (String, &'static str, &'static str) {
    let family = match name {
        "x" | "y" | "z" => "r".to_string(),
        _ if name.len() > 1 && name.ends_with(['1', '2', '3', '4', 'x', 'y', 'z']) => {
            name[..name.len() - 1].to_string()
        }
        _ => name.to_string(),
    };
    let (title, unit) = match family.as_str() {
        "q" => ("attitude quaternion, scalar last", "-"),
        "w" => ("body rate", "rad/s"),
        "a" => ("angular acceleration", "rad/s^2"),
        "T" => ("torque", "N m"),
        "r" => ("position", "m"),
        "v" => ("velocity", "m/s"),
        "F" => ("force, body axes", "N"),
        "tq" => ("target attitude quaternion, scalar last", "-"),
        "tw" => ("target body rate", "rad/s"),
        _ => ("", ""),
    };
    (family, title, unit)
}

/// The trajectory's columns grouped into panels, in the order of the table.
fn panels(t: &Trajectory, bounds: &[ControlBound]) -> Vec<Panel> {
    let mut out: Vec<(String, Panel)> = Vec::new();
    let columns = t
        .state_names
        .iter()
        .enumerate()
        .map(|(j, n)| (n, t.states.iter().map(|row| row[j]).collect::<Vec<_>>()))
        .chain(
            t.control_names
                .iter()
                .enumerate()
                .map(|(j, n)| (n, t.controls.iter().map(|row| row[j]).collect())),
        );
    for (name, values) in columns {
        let (family, title, unit) = quantity(name);
        let title = if title.is_empty() {
            name.as_str()
        } else {
            title
        };
        let bound = bounds
            .iter()
            .find(|b| &b.column == name)
            .map(|b| (b.lower, b.upper));
        let series = Series {
            label: name.clone(),
            values,
            bound,
        };
        match out.iter_mut().find(|(f, _)| *f == family) {
            Some((_, p)) => p.series.push(series),
            None => out.push((
                family,
                Panel {
                    title: title.to_string(),
                    unit: unit.to_string(),
                    series: vec![series],
                },
            )),
        }
    }
    out.into_iter().map(|(_, p)| p).collect()
}

/// `[lo, hi]` of the values, widened by 5 % (a constant series gets a unit range).
fn range<'a>(values: impl Iterator<Item = &'a f64>) -> (f64, f64) {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
            (a.min(v), b.max(v))
        });
    if !lo.is_finite() {
        return (-1.0, 1.0);
    }
    let pad = if hi > lo {
        0.05 * (hi - lo)
    } else {
        0.5 * lo.abs().max(1.0)
    };
    (lo - pad, hi + pad)
}

fn plot_error(e: impl std::fmt::Display) -> CliError {
    CliError::Failed(format!("drawing the figure: {e}"))
}

/// A panel of the figures: `f64` axes on the SVG backend.
type Chart<'a, 'b> = ChartContext<'a, SVGBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// The bounds `(lower, upper)` as dashed horizontal lines over `x = (from, to)`.
fn draw_bounds(
    chart: &mut Chart<'_, '_>,
    x: (f64, f64),
    (lower, upper): (f64, f64),
    style: ShapeStyle,
) -> Result<(), CliError> {
    for level in [lower, upper] {
        chart
            .draw_series(DashedLineSeries::new(
                [(x.0, level), (x.1, level)],
                6,
                4,
                style,
            ))
            .map_err(plot_error)?;
    }
    Ok(())
}

/// The legend of the labelled series at `position`.
fn draw_legend<'a, 'b: 'a>(
    chart: &mut Chart<'a, 'b>,
    position: SeriesLabelPosition,
) -> Result<(), CliError> {
    chart
        .configure_series_labels()
        .position(position)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(plot_error)
}

/// The SVG of the trajectory's time histories under `title`; `bounds` are drawn on the
/// control panels.
pub fn time_histories(
    t: &Trajectory,
    bounds: &[ControlBound],
    title: &str,
) -> Result<String, CliError> {
    if t.len() < 2 {
        return Err(CliError::Failed(
            "a figure needs at least two samples".into(),
        ));
    }
    let mut panels = panels(t, bounds);
    panels.push(Panel {
        title: "speed law lambda(tau) = dtau/dt".into(),
        unit: "1/s".into(),
        series: vec![Series {
            label: "lambda".into(),
            values: t.lambda.clone(),
            bound: None,
        }],
    });
    let mut svg = String::new();
    {
        let height = PANEL.1 * panels.len() as u32 + 40;
        let root = SVGBackend::with_string(&mut svg, (PANEL.0, height)).into_drawing_area();
        root.fill(&WHITE).map_err(plot_error)?;
        let root = root.titled(title, ("sans-serif", 22)).map_err(plot_error)?;
        let areas = root.split_evenly((panels.len(), 1));
        let last = panels.len() - 1;
        for (i, (area, panel)) in areas.iter().zip(&panels).enumerate() {
            // the speed law is drawn against tau, everything else against t
            let (xs, x_label) = if i == last {
                (&t.tau, "tau")
            } else {
                (&t.t, "t (s)")
            };
            let x_range = range(xs.iter());
            let x_range = (xs[0], xs[xs.len() - 1].max(x_range.0));
            let bound_values: Vec<f64> = panel
                .series
                .iter()
                .filter_map(|s| s.bound)
                .flat_map(|(lo, hi)| [lo, hi])
                .collect();
            let y_range = range(
                panel
                    .series
                    .iter()
                    .flat_map(|s| s.values.iter())
                    .chain(&bound_values),
            );
            let mut chart = ChartBuilder::on(area)
                .margin(8)
                .caption(&panel.title, ("sans-serif", 16))
                .x_label_area_size(36)
                .y_label_area_size(64)
                .build_cartesian_2d(x_range.0..x_range.1, y_range.0..y_range.1)
                .map_err(plot_error)?;
            chart
                .configure_mesh()
                .x_desc(x_label)
                .y_desc(panel.unit.as_str())
                .draw()
                .map_err(plot_error)?;
            for (k, s) in panel.series.iter().enumerate() {
                let color = Palette99::pick(k).to_rgba();
                chart
                    .draw_series(LineSeries::new(
                        xs.iter().copied().zip(s.values.iter().copied()),
                        color.stroke_width(2),
                    ))
                    .map_err(plot_error)?
                    .label(s.label.as_str())
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
                    });
                if let Some(bound) = s.bound {
                    draw_bounds(&mut chart, x_range, bound, color.stroke_width(1))?;
                }
            }
            draw_legend(&mut chart, SeriesLabelPosition::UpperRight)?;
        }
        root.present().map_err(plot_error)?;
    }
    Ok(svg)
}

/// One method's trajectory in a [`comparison`] figure.
pub struct Curve {
    /// The legend entry (method and `t_f`).
    pub label: String,
    /// The trajectory, with the attitude table's columns `wx, wy, wz, Tx, Ty, Tz`.
    pub trajectory: Trajectory,
}

/// The SVG comparing slews as the paper's figures do: the torque (left, bounds dashed) and
/// the body rate (right) about each body axis against time, one colour per method.
pub fn comparison(
    curves: &[Curve],
    bounds: &[ControlBound],
    title: &str,
) -> Result<String, CliError> {
    const AXES: [(&str, &str); 3] = [("Tx", "wx"), ("Ty", "wy"), ("Tz", "wz")];
    let column = |t: &Trajectory, name: &str| -> Option<Vec<f64>> {
        if let Some(j) = t.control_names.iter().position(|n| n == name) {
            return Some(t.controls.iter().map(|r| r[j]).collect());
        }
        let j = t.state_names.iter().position(|n| n == name)?;
        Some(t.states.iter().map(|r| r[j]).collect())
    };
    let mut data = Vec::new();
    for c in curves {
        let mut cols = Vec::new();
        for name in AXES.iter().flat_map(|&(a, b)| [a, b]) {
            let v = column(&c.trajectory, name).ok_or_else(|| {
                CliError::Failed(format!("{}: the trajectory has no column {name}", c.label))
            })?;
            cols.push(v);
        }
        if c.trajectory.len() < 2 {
            return Err(CliError::Failed(format!(
                "{}: fewer than two samples",
                c.label
            )));
        }
        data.push(cols);
    }
    let t_max = curves
        .iter()
        .map(|c| c.trajectory.final_time())
        .fold(0.0, f64::max);
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (PANEL.0 * 3 / 2, PANEL.1 * 3 + 40))
            .into_drawing_area();
        root.fill(&WHITE).map_err(plot_error)?;
        let root = root.titled(title, ("sans-serif", 20)).map_err(plot_error)?;
        let areas = root.split_evenly((3, 2));
        for (k, area) in areas.iter().enumerate() {
            let (axis, torque) = (k / 2, k % 2 == 0);
            let name = if torque { AXES[axis].0 } else { AXES[axis].1 };
            let col = 2 * axis + usize::from(!torque);
            let bound = bounds
                .iter()
                .find(|b| torque && b.column == name)
                .map(|b| (b.lower, b.upper));
            let y = range(
                data.iter()
                    .flat_map(|cols| cols[col].iter())
                    .chain(bound.iter().flat_map(|(lo, hi)| [lo, hi])),
            );
            let (caption, unit) = if torque {
                (format!("torque {name}"), "N m")
            } else {
                (format!("body rate {name}"), "rad/s")
            };
            let mut chart = ChartBuilder::on(area)
                .margin(8)
                .caption(caption, ("sans-serif", 15))
                .x_label_area_size(34)
                .y_label_area_size(60)
                .build_cartesian_2d(0.0..t_max, y.0..y.1)
                .map_err(plot_error)?;
            chart
                .configure_mesh()
                .x_desc("t (s)")
                .y_desc(unit)
                .draw()
                .map_err(plot_error)?;
            for (m, (c, cols)) in curves.iter().zip(&data).enumerate() {
                let color = Palette99::pick(m).to_rgba();
                let series = chart
                    .draw_series(LineSeries::new(
                        c.trajectory
                            .t
                            .iter()
                            .copied()
                            .zip(cols[col].iter().copied()),
                        color.stroke_width(2),
                    ))
                    .map_err(plot_error)?;
                if k == 0 {
                    series.label(c.label.as_str()).legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
                    });
                }
            }
            if let Some(bound) = bound {
                draw_bounds(&mut chart, (0.0, t_max), bound, BLACK.stroke_width(1))?;
            }
            if k == 0 {
                draw_legend(&mut chart, SeriesLabelPosition::LowerLeft)?;
            }
        }
        root.present().map_err(plot_error)?;
    }
    Ok(svg)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn trajectory() -> Trajectory {
        let n = 11;
        let t: Vec<f64> = (0..n).map(|i| i as f64 * 0.3).collect();
        Trajectory {
            tau: t.iter().map(|v| v / 3.0).collect(),
            lambda: vec![1.0 / 3.0; n],
            state_names: ["q1", "q2", "q3", "q4", "wx", "wy", "wz"]
                .map(String::from)
                .to_vec(),
            states: t
                .iter()
                .map(|&v| vec![0.0, 0.0, v.sin(), v.cos(), 0.0, 0.0, v])
                .collect(),
            control_names: ["Tx", "Ty", "Tz"].map(String::from).to_vec(),
            controls: t.iter().map(|&v| vec![0.1, -0.1, v.cos()]).collect(),
            t,
        }
    }

    #[test]
    fn columns_are_grouped_by_quantity() {
        let p = panels(&trajectory(), &symmetric(&["Tx", "Ty", "Tz"], &[1.0; 3]));
        let titles: Vec<&str> = p.iter().map(|p| p.title.as_str()).collect();
        assert_eq!(
            titles,
            ["attitude quaternion, scalar last", "body rate", "torque"]
        );
        assert_eq!(p[0].series.len(), 4);
        assert_eq!(p[2].series[2].bound, Some((-1.0, 1.0)));
        assert_eq!(quantity("x").0, "r");
        assert_eq!(quantity("vx").0, "v");
        assert_eq!(quantity("tq3").0, "tq");
        assert_eq!(quantity("twz").0, "tw");
    }

    #[test]
    fn the_figure_is_svg_with_labelled_axes() {
        let svg = time_histories(
            &trajectory(),
            &symmetric(&["Tx", "Ty", "Tz"], &[1.0; 3]),
            "test",
        )
        .unwrap();
        assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
        for label in [
            "t (s)", "tau", "torque", "N m", "rad/s", "Tz", "q4", "lambda",
        ] {
            assert!(svg.contains(label), "no {label:?} in the figure");
        }
        // one figure of a single sample is refused
        let mut one = trajectory();
        one.t.truncate(1);
        assert!(time_histories(&one, &[], "x").is_err());
    }
}
