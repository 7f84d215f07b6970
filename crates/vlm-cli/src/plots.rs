//! PNG plots of the datasheet (plotters, bitmap backend, bundled DejaVu Sans).

use std::path::{Path, PathBuf};

use plotters::prelude::*;
use plotters::style::{FontStyle, register_font};
use vlm_core::characterize::Datasheet;

static FONT: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");
const SIZE: (u32, u32) = (900, 600);

type PlotResult = Result<(), (PathBuf, String)>;

fn err(path: &Path) -> impl Fn(String) -> (PathBuf, String) + '_ {
    move |e| (path.to_owned(), e)
}

fn colour(k: usize) -> RGBColor {
    [
        RGBColor(31, 119, 180),
        RGBColor(255, 127, 14),
        RGBColor(44, 160, 44),
        RGBColor(214, 39, 40),
        RGBColor(148, 103, 189),
    ][k % 5]
}

/// One chart of a series per tank pressure, axes linear or logarithmic.
#[allow(clippy::too_many_arguments)]
fn chart(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[(String, Vec<(f64, f64)>)],
    log_x: bool,
    log_y: bool,
) -> PlotResult {
    let e = err(path);
    let pts = series
        .iter()
        .flat_map(|s| s.1.iter())
        .filter(|p| p.0.is_finite() && p.1.is_finite() && (!log_x || p.0 > 0.0) && (!log_y || p.1 > 0.0));
    let (mut x0, mut x1, mut y0, mut y1) =
        (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
    for p in pts {
        x0 = x0.min(p.0);
        x1 = x1.max(p.0);
        y0 = y0.min(p.1);
        y1 = y1.max(p.1);
    }
    if !x0.is_finite() || !y0.is_finite() {
        return Ok(());
    }
    if log_y {
        // Impulses vanish continuously at the minimum on-time: show twelve decades.
        y0 = y0.max(y1 * 1e-12);
    } else {
        y0 = y0.min(0.0);
        y1 *= 1.05;
    }
    if x1 <= x0 {
        x1 = x0 + 1.0;
    }
    if y1 <= y0 {
        y1 = y0 + 1.0;
    }
    let root = BitMapBackend::new(path, SIZE).into_drawing_area();
    root.fill(&WHITE).map_err(|x| e(x.to_string()))?;
    let mut b = ChartBuilder::on(&root);
    b.caption(title, ("sans-serif", 22)).margin(15).x_label_area_size(45).y_label_area_size(80);
    macro_rules! draw {
        ($c:expr) => {{
            let mut c = $c;
            c.configure_mesh()
                .x_label_formatter(&|v: &f64| tick(*v, log_x))
                .y_label_formatter(&|v: &f64| tick(*v, log_y))
                .x_desc(x_label)
                .y_desc(y_label)
                .label_style(("sans-serif", 14))
                .draw()
                .map_err(|x| e(x.to_string()))?;
            for (k, (name, pts)) in series.iter().enumerate() {
                let col = colour(k);
                let ok: Vec<(f64, f64)> = pts
                    .iter()
                    .copied()
                    .filter(|p| {
                        p.0.is_finite() && p.1.is_finite() && (!log_x || p.0 > 0.0) && (!log_y || p.1 >= y0)
                    })
                    .collect();
                c.draw_series(LineSeries::new(ok.iter().copied(), col.stroke_width(2)))
                    .map_err(|x| e(x.to_string()))?
                    .label(name.as_str())
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], col.stroke_width(2)));
                if ok.len() < 60 {
                    c.draw_series(ok.iter().map(|p| Circle::new(*p, 3, col.filled())))
                        .map_err(|x| e(x.to_string()))?;
                }
            }
            c.configure_series_labels()
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .label_font(("sans-serif", 14))
                .position(SeriesLabelPosition::UpperLeft)
                .draw()
                .map_err(|x| e(x.to_string()))?;
        }};
    }
    match (log_x, log_y) {
        (true, true) => {
            let c = b.build_cartesian_2d((x0..x1).log_scale(), (y0..y1).log_scale());
            draw!(c.map_err(|x| e(x.to_string()))?);
        }
        (true, false) => {
            let c = b.build_cartesian_2d((x0..x1).log_scale(), y0..y1);
            draw!(c.map_err(|x| e(x.to_string()))?);
        }
        (false, true) => {
            let c = b.build_cartesian_2d(x0..x1, (y0..y1).log_scale());
            draw!(c.map_err(|x| e(x.to_string()))?);
        }
        (false, false) => {
            let c = b.build_cartesian_2d(x0..x1, y0..y1);
            draw!(c.map_err(|x| e(x.to_string()))?);
        }
    }
    root.present().map_err(|x| e(x.to_string()))
}

/// A tick label: `1e-6` on a logarithmic axis, up to four significant digits otherwise.
fn tick(v: f64, log: bool) -> String {
    if log {
        format!("{v:.0e}")
    } else {
        let s = format!("{v:.4}");
        let s = s.trim_end_matches('0');
        s.trim_end_matches('.').to_owned()
    }
}

fn label(p_pa: f64) -> String {
    format!("{:.2} bar", p_pa / 1e5)
}

/// Writes impulse_bit.png, duty.png, isp.png, build_up.png and tail_off.png into `dir`.
///
/// # Errors
///
/// The file and the reason when a plot cannot be drawn or written.
pub fn write_all(s: &Datasheet, dir: &Path) -> PlotResult {
    // Registering twice is harmless (the second replaces the first).
    register_font("sans-serif", FontStyle::Normal, FONT)
        .map_err(|_| (dir.to_owned(), "cannot load the bundled font".to_owned()))?;
    let per = |f: &dyn Fn(&vlm_core::characterize::AtPressure) -> Vec<(f64, f64)>| -> Vec<(String, Vec<(f64, f64)>)> {
        s.pressures.iter().map(|a| (label(a.tank_pressure_pa), f(a))).collect()
    };
    let name = format!("thruster {} of '{}'", s.options.thruster, s.scenario);
    chart(
        &dir.join("impulse_bit.png"),
        &format!("Impulse bit against on-time, {name}"),
        "on-time (ms)",
        "impulse bit (N s)",
        &per(&|a| a.pulses.iter().map(|p| (p.on_time_s * 1e3, p.impulse_n_s)).collect()),
        true,
        true,
    )?;
    chart(
        &dir.join("duty.png"),
        &format!("Steady thrust against duty at {} Hz, {name}", s.pwm_frequency_hz),
        "duty",
        "thrust (mN)",
        &per(&|a| a.duty.iter().map(|d| (d.duty, d.thrust_n * 1e3)).collect()),
        false,
        false,
    )?;
    chart(
        &dir.join("isp.png"),
        &format!("Specific impulse against thrust, {name}"),
        "thrust (mN)",
        "Isp (s)",
        &per(&|a| {
            a.duty
                .iter()
                .filter(|d| d.thrust_n > 1e-6)
                .map(|d| (d.thrust_n * 1e3, d.specific_impulse_s))
                .collect()
        }),
        false,
        false,
    )?;
    chart(
        &dir.join("build_up.png"),
        &format!("Thrust build-up (command on at 0), {name}"),
        "time (ms)",
        "thrust (mN)",
        &per(&|a| a.step.build_up.iter().map(|p| (p.0 * 1e3, p.1 * 1e3)).collect()),
        false,
        false,
    )?;
    chart(
        &dir.join("tail_off.png"),
        &format!("Thrust tail-off (command off at 0), {name}"),
        "time (ms)",
        "thrust (mN)",
        &per(&|a| a.step.tail_off.iter().map(|p| (p.0 * 1e3, p.1 * 1e3)).collect()),
        false,
        false,
    )
}
