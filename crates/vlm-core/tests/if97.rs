//! IAPWS-IF97 water properties (module `water`, through the `seuif97` crate) against the
//! release's verification tables, and the saturation-curve option `thruster.saturation`:
//! the default (`antoine`, eq. (11)) keeps the paper scenario bit-identical to the code
//! before the option existed, `if97` runs.

use vlm_core::saturation::{Antoine, Linearization, SaturatedVapour, SaturationCurve, VapourModel};
use vlm_core::scenario::Scenario;
use vlm_core::system::{Observer, Sample, Simulation};
use vlm_core::thruster::{ExhaustTemperature, Thruster, ThrusterParams};
use vlm_core::water::{self, WaterState};

/// `|got - want| <= half a unit in the last of the nine significant digits that the IF97
/// release prints` (IAPWS R7-97(2012), Tables 5, 15, 35, 36 give every value as
/// `0.ddddddddd e n`): the tolerance is the table's own rounding.
fn assert_nine_digits(got: f64, want: f64, what: &str) {
    let last_digit = 10f64.powf(want.abs().log10().floor() - 8.0);
    assert!(
        (got - want).abs() <= 0.5 * last_digit,
        "{what}: {got:.12e}, table {want:.9e} (off by {:.2} in the 9th digit)",
        (got - want) / last_digit
    );
}

const MPA: f64 = 1e6;
const KJ: f64 = 1e3;

/// IF97 Table 35: saturation pressure from eq. (30), T in K, p in MPa.
const TABLE_35: [(f64, f64); 3] = [(300.0, 0.353658941e-2), (500.0, 0.263889776e1), (600.0, 0.123443146e2)];

/// IF97 Table 36: saturation temperature from eq. (31), p in MPa, T in K.
const TABLE_36: [(f64, f64); 3] = [(0.1, 0.372755919e3), (1.0, 0.453035632e3), (10.0, 0.584149488e3)];

/// One row of Tables 5 and 15: T (K), p (MPa), then v (m^3/kg), h (kJ/kg), u (kJ/kg),
/// s (kJ/(kg K)), cp (kJ/(kg K)), w (m/s).
type Row = (f64, f64, [f64; 6]);

/// IF97 Table 5: region 1, eq. (7).
const TABLE_5: [Row; 3] = [
    (300.0, 3.0, [0.100215168e-2, 0.115331273e3, 0.112324818e3, 0.392294792, 0.417301218e1, 0.150773921e4]),
    (300.0, 80.0, [0.971180894e-3, 0.184142828e3, 0.106448356e3, 0.368563852, 0.401008987e1, 0.163469054e4]),
    (500.0, 3.0, [0.120241800e-2, 0.975542239e3, 0.971934985e3, 0.258041912e1, 0.465580682e1, 0.124071337e4]),
];

/// IF97 Table 15: region 2, eq. (15).
const TABLE_15: [Row; 3] = [
    (
        300.0,
        0.0035,
        [0.394913866e2, 0.254991145e4, 0.241169160e4, 0.852238967e1, 0.191300162e1, 0.427920172e3],
    ),
    (
        700.0,
        0.0035,
        [0.923015898e2, 0.333568375e4, 0.301262819e4, 0.101749996e2, 0.208141274e1, 0.644289068e3],
    ),
    (
        700.0,
        30.0,
        [0.542946619e-2, 0.263149474e4, 0.246861076e4, 0.517540298e1, 0.103505092e2, 0.480386523e3],
    ),
];

fn check_row(state: &WaterState, (t, p, want): &Row, table: &str) {
    let got = [
        state.specific_volume_m3_kg,
        state.enthalpy_j_kg / KJ,
        state.internal_energy_j_kg / KJ,
        state.entropy_j_kg_k / KJ,
        state.cp_j_kg_k / KJ,
        state.speed_of_sound_m_s,
    ];
    for ((name, g), w) in ["v", "h", "u", "s", "cp", "w"].iter().zip(got).zip(want) {
        assert_nine_digits(g, *w, &format!("{table}, {t} K, {p} MPa, {name}"));
    }
}

#[test]
fn if97_saturation_pressure_matches_table_35() {
    for (t, p) in TABLE_35 {
        assert_nine_digits(water::saturation_pressure_pa(t) / MPA, p, &format!("Table 35, {t} K"));
    }
}

#[test]
fn if97_saturation_temperature_matches_table_36() {
    for (p, t) in TABLE_36 {
        assert_nine_digits(water::saturation_temperature_k(p * MPA), t, &format!("Table 36, {p} MPa"));
    }
}

#[test]
fn if97_region_1_matches_table_5() {
    for row in &TABLE_5 {
        check_row(&water::region1_state(row.0, row.1 * MPA), row, "Table 5");
    }
}

#[test]
fn if97_region_2_matches_table_15() {
    for row in &TABLE_15 {
        check_row(&water::region2_state(row.0, row.1 * MPA), row, "Table 15");
    }
}

struct Discard;

impl Observer for Discard {
    fn sample(&mut self, _: &Sample) {}
}

/// The run summary as canonical JSON (shortest round-trip floats, so equal text means equal
/// bits), without the two wall-clock fields.
fn summary_json(scenario: &Scenario) -> String {
    let mut sim = Simulation::try_from(scenario).expect("valid scenario");
    let summary = sim.run(&mut Discard).expect("runs");
    let mut v = serde_json::to_value(&summary).expect("json");
    let map = v.as_object_mut().expect("object");
    map.remove("wall_time_s");
    map.remove("real_time_factor");
    serde_json::to_string_pretty(&v).expect("json") + "\n"
}

/// `tests/data/paper_summary_antoine.json` was written by this function run on the code
/// before `thruster.saturation` existed (main at e989cdc, where the Antoine curve was the
/// only one), and re-pinned once since, when the feed-forward's thrust inverse got its closed
/// form (CHANGELOG, issue 25: total impulse -9.6e-10 relative, the final attitude error
/// +4.3e-11). The default scenario must still give exactly that summary: every float to the
/// bit, every step and event count. On a mismatch the new summary is written next to the
/// test binaries (`CARGO_TARGET_TMPDIR`) for a diff.
#[test]
fn default_paper_summary_is_bit_identical_to_before_the_saturation_option() {
    let expected = include_str!("data/paper_summary_antoine.json");
    let actual = summary_json(&Scenario::paper());
    if actual != expected {
        let out = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("paper_summary_actual.json");
        std::fs::write(&out, &actual).expect("write");
        panic!("the paper scenario's summary changed; new summary in {}", out.display());
    }
}

/// The same for the paths the default does not take: the paper scenario's first 5 s with
/// the exact terms (`nozzle_flow_model` and `pressure_model` = `antoine`: the Newton
/// inversion of (19)), and with the literal exhaust temperature `T_1 = T_sat(p1)`. The
/// fixtures `tests/data/paper_5s_exact_antoine.json` and
/// `paper_5s_exhaust_saturation_antoine.json` were written by `summary_json` of these
/// scenarios on main at e989cdc, before `thruster.saturation` existed, and re-pinned once,
/// with the default's, when the Newton inversion of (19) stopped at its converged step and
/// the feed-forward got its closed form (CHANGELOG, issue 25: total impulse +2.8e-14 and
/// +2.1e-14 relative).
#[test]
fn antoine_exact_and_literal_modes_are_bit_identical_to_before_the_saturation_option() {
    let mut exact = Scenario::paper();
    exact.duration_s = 5.0;
    exact.thruster.nozzle_flow_model = VapourModel::Antoine;
    exact.thruster.pressure_model = VapourModel::Antoine;
    let mut literal = Scenario::paper();
    literal.duration_s = 5.0;
    literal.thruster.exhaust_temperature = ExhaustTemperature::Saturation;
    for (scenario, expected, name) in [
        (exact, include_str!("data/paper_5s_exact_antoine.json"), "paper_5s_exact_antoine"),
        (
            literal,
            include_str!("data/paper_5s_exhaust_saturation_antoine.json"),
            "paper_5s_exhaust_saturation_antoine",
        ),
    ] {
        let actual = summary_json(&scenario);
        if actual != expected {
            let out = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("{name}_actual.json"));
            std::fs::write(&out, &actual).expect("write");
            panic!("{name}: the summary changed; new summary in {}", out.display());
        }
    }
}

const BAR: f64 = 1e5;

/// The saturated-state functions are region 1 (liquid) and region 2 (vapour) at
/// `(T_sat(p), p)` (compared just inside each region: eqs. (30) and (31) invert each other
/// only to round-off), their difference is the latent heat, and (30) inverts (31).
#[test]
fn if97_saturated_properties_are_regions_1_and_2_on_the_saturation_line() {
    for p in [0.01 * BAR, BAR, 3.0 * BAR, 5.0 * BAR, 10.0 * BAR, 100.0 * BAR] {
        let t = water::saturation_temperature_k(p);
        assert!((water::saturation_pressure_pa(t) - p).abs() < 1e-12 * p, "{p} Pa");
        let liquid = water::region1_state(t, p * (1.0 + 1e-12));
        let vapour = water::region2_state(t, p * (1.0 - 1e-12));
        let hl = water::saturated_liquid_enthalpy_j_kg(p);
        let hv = water::saturated_vapour_enthalpy_j_kg(p);
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-9 * b.abs();
        assert!(close(hl, liquid.enthalpy_j_kg), "{p} Pa: h' {hl} vs {}", liquid.enthalpy_j_kg);
        assert!(close(hv, vapour.enthalpy_j_kg), "{p} Pa: h'' {hv} vs {}", vapour.enthalpy_j_kg);
        assert!(close(water::saturated_liquid_cp_j_kg_k(p), liquid.cp_j_kg_k), "{p} Pa: cp'");
        assert!(close(water::saturated_vapour_cp_j_kg_k(p), vapour.cp_j_kg_k), "{p} Pa: cp''");
        assert_eq!(water::latent_heat_j_kg(p), hv - hl);
        assert!(hv > hl && water::saturated_vapour_cp_j_kg_k(p) > 0.0);
    }
}

/// The slope of eq. (31) (a central difference of the crate's curve) against the
/// Clausius-Clapeyron slope `T (v'' - v') / (h'' - h')` of the region 1 and 2 equations:
/// they are independent, and agree to the consistency IF97 keeps between its regions
/// (measured: 1.3e-5 to 6.1e-5 relative at 1-10 bar).
#[test]
fn if97_slope_agrees_with_clausius_clapeyron() {
    for p in [BAR, 2.0 * BAR, 3.0 * BAR, 5.0 * BAR, 10.0 * BAR] {
        let t = water::saturation_temperature_k(p);
        let dv = water::saturated_vapour_specific_volume_m3_kg(p)
            - water::saturated_liquid_specific_volume_m3_kg(p);
        let clapeyron = t * dv / water::latent_heat_j_kg(p);
        let slope = water::dsaturation_temperature_dpressure_k_pa(p);
        assert!((slope / clapeyron - 1.0).abs() < 1e-4, "{p} Pa: {slope:e} vs {clapeyron:e}");
        // And against a fourth-order difference with a larger step: the difference itself is
        // accurate to well below that.
        let h = 1e-3 * p;
        let f = water::saturation_temperature_k;
        let d4 = (f(p - 2.0 * h) - 8.0 * f(p - h) + 8.0 * f(p + h) - f(p + 2.0 * h)) / (12.0 * h);
        assert!((slope / d4 - 1.0).abs() < 1e-8, "{p} Pa: {slope:e} vs {d4:e}");
    }
}

#[test]
fn if97_functions_are_nan_outside_their_range() {
    assert!(water::saturation_temperature_k(600.0).is_nan());
    assert!(water::saturation_temperature_k(23e6).is_nan());
    assert!(water::saturation_pressure_pa(273.0).is_nan());
    assert!(water::saturation_pressure_pa(650.0).is_nan());
    assert!(water::latent_heat_j_kg(-1.0).is_nan());
    assert!(water::region1_state(300.0, 1000.0).enthalpy_j_kg.is_nan(), "below p_sat(300 K): vapour");
    assert!(water::region2_state(300.0, 1e6).enthalpy_j_kg.is_nan(), "above p_sat(300 K): liquid");
    // The ends of the range themselves are in it.
    for p in [water::MIN_SATURATION_PRESSURE_PA, water::CRITICAL_PRESSURE_PA] {
        assert!(water::saturation_temperature_k(p).is_finite(), "{p} Pa");
        assert!(water::dsaturation_temperature_dpressure_k_pa(p).is_finite(), "{p} Pa");
    }
    let t_min = water::saturation_temperature_k(water::MIN_SATURATION_PRESSURE_PA);
    assert!((t_min - water::MIN_SATURATION_TEMPERATURE_K).abs() < 1e-6, "{t_min}");
}

fn if97_vapour(model: VapourModel) -> SaturatedVapour {
    let an = Antoine::WATER;
    let lin = Linearization::taylor_if97(3.0 * BAR);
    SaturatedVapour::with_curve(an, SaturationCurve::If97, lin, model, model, an.pressure_range_pa().0)
}

/// With `if97` the exact terms are `p / sqrt(T)` and `p / T` with IF97's `T_sat(p)`, the
/// pressure relation inverts them, and the Taylor coefficients are their slopes at `p_s`
/// (central differences, independent of the closed forms).
#[test]
fn if97_curve_enters_the_exact_terms_and_the_taylor_coefficients() {
    let exact = if97_vapour(VapourModel::Antoine);
    for p in [1.5 * BAR, 3.0 * BAR, 5.0 * BAR] {
        let t = water::saturation_temperature_k(p);
        assert!((exact.flow_temperature_k(p) - t).abs() < 1e-12 * t, "{p} Pa");
        assert!((exact.saturation_temperature_k(p) - t).abs() < 1e-12 * t, "{p} Pa");
        assert!((exact.density_term(p) - p / t).abs() < 1e-12 * p / t, "{p} Pa");
    }
    for model in [VapourModel::Linearized, VapourModel::Antoine] {
        let v = if97_vapour(model);
        for p in [10.0, 1e3, 0.5 * BAR, v.knee_pa(), BAR, 2.0 * BAR, 3.0 * BAR, 5.0 * BAR, 20.0 * BAR] {
            let back = v.pressure_from_density_term(v.density_term(p));
            assert!((back - p).abs() < 1e-10 * p, "{model:?}: {p} Pa -> {back}");
        }
        let k = v.knee_pa();
        let (below, at) = (v.flow_term(k * (1.0 - 1e-12)), v.flow_term(k));
        assert!((at - below).abs() < 1e-9 * at, "{model:?}: flow term jumps at the knee");
    }
    for p_s in [1.5 * BAR, 3.0 * BAR, 4.5 * BAR] {
        let lin = Linearization::taylor_if97(p_s);
        let h = p_s * 1e-4;
        let f1 = |p: f64| p / water::saturation_temperature_k(p).sqrt();
        let f2 = |p: f64| p / water::saturation_temperature_k(p);
        let d1 = (f1(p_s + h) - f1(p_s - h)) / (2.0 * h);
        let d2 = (f2(p_s + h) - f2(p_s - h)) / (2.0 * h);
        assert!((lin.alpha1 - d1).abs() < 1e-7 * d1, "alpha1 {} vs {d1}", lin.alpha1);
        assert!((lin.alpha2 - d2).abs() < 1e-7 * d2, "alpha2 {} vs {d2}", lin.alpha2);
        assert!((lin.flow_term(p_s) - f1(p_s)).abs() < 1e-12 * f1(p_s));
        assert!((lin.density_term(p_s) - f2(p_s)).abs() < 1e-12 * f2(p_s));
    }
}

/// Antoine (11) with the paper's coefficients against IF97 (31): within 0.5 K over the
/// paper's 1-5 bar; the Taylor slopes at 3 bar within 0.1 %, the intercepts (differences of
/// numbers 12-24 times larger) within 1 % (measured: 0.45 % and 0.47 %).
#[test]
fn antoine_and_if97_agree_within_half_a_kelvin_over_1_to_5_bar() {
    let an = Antoine::WATER;
    for i in 0..=400 {
        let p = BAR + f64::from(i) * 0.01 * BAR;
        let d = an.temperature_k(p) - water::saturation_temperature_k(p);
        assert!(d.abs() < 0.5, "{p} Pa: Antoine - IF97 = {d} K");
    }
    let (a, b) = (Linearization::taylor(&an, 3.0 * BAR), Linearization::taylor_if97(3.0 * BAR));
    for (name, x, y, tol) in [
        ("alpha1", a.alpha1, b.alpha1, 1e-3),
        ("beta1", a.beta1, b.beta1, 1e-2),
        ("alpha2", a.alpha2, b.alpha2, 1e-3),
        ("beta2", a.beta2, b.beta2, 1e-2),
    ] {
        assert!((x / y - 1.0).abs() < tol, "{name}: Antoine {x}, IF97 {y}");
    }
}

fn thruster(saturation: SaturationCurve, exact: bool, exhaust: ExhaustTemperature) -> Thruster {
    let model = if exact { VapourModel::Antoine } else { VapourModel::Linearized };
    Thruster::new(ThrusterParams {
        saturation,
        nozzle_flow_model: model,
        pressure_model: model,
        exhaust_temperature: exhaust,
        ..ThrusterParams::default()
    })
    .expect("valid")
}

/// docs/validation.md "Antoine against IF97": the table printed here
/// (`cargo test -p vlm-core --test if97 antoine_against_if97_table -- --nocapture`).
/// Asserts what the doc says of it: with the flow-consistent exhaust temperature the thrust
/// at a given chamber pressure is `C_F p1 A_t` whatever the curve, so only the mass flow and
/// Isp move, by `sqrt(T_Antoine / T_IF97)` in the exact mode.
#[test]
fn antoine_against_if97_table() {
    let an = Antoine::WATER;
    let (mut worst, mut at) = (0.0_f64, 0.0);
    let (mut least, mut least_at) = (f64::INFINITY, 0.0);
    let mut sum_abs = 0.0;
    for i in 0..=400 {
        let p = BAR + f64::from(i) * 0.01 * BAR;
        let d = an.temperature_k(p) - water::saturation_temperature_k(p);
        sum_abs += d.abs();
        if d.abs() > worst.abs() {
            (worst, at) = (d, p);
        }
        if d.abs() < least.abs() {
            (least, least_at) = (d, p);
        }
    }
    println!(
        "T_sat over 1-5 bar (401 points, 0.01 bar apart), Antoine - IF97: largest {worst:+.4} K at {:.2} bar, \
         smallest {least:+.4} K at {:.2} bar, mean |difference| {:.4} K",
        at / BAR,
        least_at / BAR,
        sum_abs / 401.0
    );
    println!();
    println!("| p, bar | T_sat Antoine (11), K | T_sat IF97 (31), K | Antoine - IF97, K |");
    println!("|---|---|---|---|");
    for p_bar in [1.0, 2.0, 3.0, 4.0, 5.0] {
        let p = p_bar * BAR;
        let (ta, ti) = (an.temperature_k(p), water::saturation_temperature_k(p));
        println!("| {p_bar:.0} | {ta:.3} | {ti:.3} | {:+.3} |", ta - ti);
    }
    println!();
    let (la, li) = (Linearization::taylor(&an, 3.0 * BAR), Linearization::taylor_if97(3.0 * BAR));
    println!("| Taylor coefficient at 3 bar | Antoine | IF97 | IF97 / Antoine - 1 |");
    println!("|---|---|---|---|");
    for (name, x, y, digits) in [
        ("alpha1, K^-1/2", la.alpha1, li.alpha1, 7),
        ("beta1, Pa K^-1/2", la.beta1, li.beta1, 3),
        ("alpha2, K^-1", la.alpha2, li.alpha2, 8),
        ("beta2, Pa/K", la.beta2, li.beta2, 4),
    ] {
        println!("| {name} | {x:.digits$} | {y:.digits$} | {:+.3} % |", 100.0 * (y / x - 1.0));
    }
    println!();
    // Beyond the curve: the model's ideal-gas vapour (19) with the paper's R_s against IF97's
    // saturated-vapour volume (region 2), and the latent heat, at the same pressures.
    let r_s = ThrusterParams::default().gas_constant_j_kg_k;
    println!(
        "| p, bar | v'' IF97, m^3/kg | R_s T_sat / p (19), m^3/kg | (19) / IF97 - 1 | latent heat IF97, kJ/kg |"
    );
    println!("|---|---|---|---|---|");
    for p_bar in [1.0, 2.0, 3.0, 4.0, 5.0] {
        let p = p_bar * BAR;
        let v = water::saturated_vapour_specific_volume_m3_kg(p);
        let ideal = r_s * water::saturation_temperature_k(p) / p;
        println!(
            "| {p_bar:.0} | {v:.4} | {ideal:.4} | {:+.2} % | {:.1} |",
            100.0 * (ideal / v - 1.0),
            water::latent_heat_j_kg(p) / KJ
        );
    }
    println!();
    println!(
        "| nozzle mode | p1, bar | thrust Antoine, mN | thrust IF97, mN | thrust IF97/Antoine - 1 | Isp Antoine, s | Isp IF97, s | Isp IF97/Antoine - 1 |"
    );
    println!("|---|---|---|---|---|---|---|---|");
    let modes = [
        ("linearised (15), flow-consistent T1 (default)", false, ExhaustTemperature::FlowConsistent),
        ("exact (3)", true, ExhaustTemperature::FlowConsistent),
        ("linearised (15), T1 = T_sat", false, ExhaustTemperature::Saturation),
    ];
    for (name, exact, exhaust) in modes {
        let a = thruster(SaturationCurve::Antoine, exact, exhaust);
        let b = thruster(SaturationCurve::If97, exact, exhaust);
        for p_bar in [1.0, 2.0, 3.0, 4.0, 5.0] {
            let p = p_bar * BAR;
            let (na, nb) = (a.nozzle().evaluate(a.vapour(), p), b.nozzle().evaluate(b.vapour(), p));
            let (fa, fb) = (na.thrust_n, nb.thrust_n);
            let (ia, ib) = (na.specific_impulse_s(), nb.specific_impulse_s());
            println!(
                "| {name} | {p_bar:.0} | {:.4} | {:.4} | {:+.2e} | {ia:.3} | {ib:.3} | {:+.3} % |",
                fa * 1e3,
                fb * 1e3,
                fb / fa - 1.0,
                100.0 * (ib / ia - 1.0)
            );
            if exhaust == ExhaustTemperature::FlowConsistent {
                assert!((fb / fa - 1.0).abs() < 1e-12, "{name}, {p_bar} bar: thrust {fa} vs {fb}");
            }
            if exact {
                let want = (water::saturation_temperature_k(p) / an.temperature_k(p)).sqrt();
                assert!((ib / ia - want).abs() < 1e-12, "{name}, {p_bar} bar: Isp ratio");
            }
            assert!((ib / ia - 1.0).abs() < 1e-3, "{name}, {p_bar} bar: Isp {ia} vs {ib}");
        }
    }
    assert!(worst.abs() < 0.5);
}

/// `thruster.saturation` in the scenario format: the default `antoine` is written out, `if97`
/// is read, anything else is refused naming the field, and the generated JSON Schema lists
/// both values.
#[test]
fn saturation_option_is_in_the_json_format_and_schema() {
    assert_eq!(Scenario::paper().thruster.saturation, SaturationCurve::Antoine);
    assert!(Scenario::paper().to_json().contains("\"saturation\": \"antoine\""));
    let sc = Scenario::from_json(r#"{"thruster": {"saturation": "if97"}}"#).expect("valid");
    assert_eq!(sc.thruster.saturation, SaturationCurve::If97);
    let e = Scenario::from_json(r#"{"thruster": {"saturation": "iapws"}}"#).unwrap_err().to_string();
    assert!(e.contains("thruster.saturation") && e.contains("if97"), "{e}");
    let schema = Scenario::json_schema().to_string();
    assert!(schema.contains("\"if97\"") && schema.contains("\"antoine\""), "schema lacks the curves");
    assert!(schema.contains("IAPWS-IF97"), "schema lacks the description");
    // With if97 the knee may not go below IF97's range (611 Pa), and the Taylor pressure
    // is checked against IF97's range instead of the Antoine fit's.
    let e = Scenario::from_json(r#"{"thruster": {"saturation": "if97", "knee_pressure_pa": 100.0}}"#)
        .unwrap_err()
        .to_string();
    assert!(e.contains("thruster.knee_pressure_pa"), "{e}");
    Scenario::from_json(
        r#"{"thruster": {"saturation": "if97", "linearization": {"taylor": {"p_s_pa": 5e4}}}}"#,
    )
    .expect("0.5 bar is on the IF97 line");
    assert!(Scenario::from_json(r#"{"thruster": {"linearization": {"taylor": {"p_s_pa": 5e4}}}}"#).is_err());
}

/// The paper scenario's first 60 s (thrust steps 0.5, 1.0, 1.25 mN on all four thrusters)
/// with `if97` in the paper's linearised modes, and its first 5 s (0.5 mN) in the exact
/// ones (the exact pressure relation is a Newton iteration per evaluation, some 30 times
/// slower): each run completes, conserves propellant, and stays within 0.5 % of the Antoine
/// run (the loops hold the thrust; the curves differ by under 0.5 K).
#[test]
fn a_scenario_runs_with_the_if97_curve() {
    let run = |saturation: SaturationCurve, exact: bool| {
        let mut sc = Scenario::paper();
        sc.thruster.saturation = saturation;
        sc.duration_s = 60.0;
        if exact {
            sc.duration_s = 5.0;
            sc.thruster.nozzle_flow_model = VapourModel::Antoine;
            sc.thruster.pressure_model = VapourModel::Antoine;
        }
        let mut sim = Simulation::try_from(&sc).expect("valid scenario");
        sim.run(&mut Discard).expect("runs")
    };
    for exact in [false, true] {
        let a = run(SaturationCurve::Antoine, exact);
        let b = run(SaturationCurve::If97, exact);
        println!(
            "exact {exact}: impulse {:.6e} / {:.6e} N s, Isp {:.3} / {:.3} s (Antoine / IF97)",
            a.total_impulse_n_s, b.total_impulse_n_s, a.mean_specific_impulse_s, b.mean_specific_impulse_s
        );
        assert!((b.simulated_time_s - a.simulated_time_s).abs() < 1e-9 && a.simulated_time_s >= 5.0);
        assert!(b.mass_balance_relative_error < 1e-9, "{}", b.mass_balance_relative_error);
        assert!((b.total_impulse_n_s / a.total_impulse_n_s - 1.0).abs() < 5e-3);
        assert!((b.mean_specific_impulse_s / a.mean_specific_impulse_s - 1.0).abs() < 5e-3);
        assert_ne!(a.mean_specific_impulse_s, b.mean_specific_impulse_s, "the curve has no effect");
    }
}
