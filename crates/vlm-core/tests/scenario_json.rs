//! Scenario documents read back exactly the numbers they were written with.

use vlm_core::scenario::{Command, Scenario};

/// Found by fuzzing (`fuzz/`, target `scenario_overrides`): serde_json's default float
/// parser is not correctly rounded and read these shortest-form numbers one ulp low, so a
/// scenario changed on `to_json` -> `from_json` (and a run from a saved scenario was not the
/// run that saved it). vlm-core enables serde_json's `float_roundtrip`.
#[test]
fn a_scenario_survives_to_json_and_from_json_bit_for_bit() {
    for x in [5.587935447692872e-8, 8.381903171539308e-8] {
        let mut s = Scenario::paper();
        s.commands.truncate(1);
        s.commands.push(Command::Thrust { at_s: x, thrust_n: vec![0.0; 4] });
        let back = Scenario::from_json(&s.to_json()).expect("a valid scenario");
        assert_eq!(
            back.commands[1].at_s().to_bits(),
            x.to_bits(),
            "{x:e} read as {:e}",
            back.commands[1].at_s()
        );
        assert_eq!(back, s);
    }
}

/// The same for many numbers of every magnitude the format allows for `duration_s`, each
/// written in its shortest form (as `to_json` writes it).
#[test]
fn from_json_reads_shortest_form_floats_exactly() {
    // A fixed xorshift sequence: reproducible, no dependency.
    let mut state = 0x9e37_79b9_7f4a_7c15_u64;
    let mut misread = Vec::new();
    for _ in 0..20_000 {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        // Uniform in [1e-6, 1e9] on a log scale, full 53-bit mantissa.
        let u = (state >> 11) as f64 / (1u64 << 53) as f64;
        let x = 10f64.powf(-6.0 + 15.0 * u);
        let s = Scenario::from_json(&format!("{{\"duration_s\": {x:?}}}")).expect("a valid scenario");
        if s.duration_s.to_bits() != x.to_bits() {
            misread.push((x, s.duration_s));
        }
    }
    assert!(
        misread.is_empty(),
        "{} of 20000 misread, e.g. {:?}",
        misread.len(),
        &misread[..misread.len().min(5)]
    );
}
