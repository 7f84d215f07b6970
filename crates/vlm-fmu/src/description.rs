//! `modelDescription.xml` of an FMU from its variable table ([`crate::variables`]).

use std::fmt::Write as _;

use vlm_core::scenario::Scenario;

use crate::variables::{Causality, FmuSettings, UNITS, variables};
use crate::{FMI_VERSION, MODEL_IDENTIFIER};

/// XML text with `&`, `<`, `>` and `"` escaped.
fn escape(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

/// A float as the model description writes it: the shortest text that reads back the same.
fn number(x: f64) -> String {
    format!("{x:?}")
}

/// The model description of an FMU of `scenario` with `settings`.
pub fn model_description(scenario: &Scenario, settings: &FmuSettings) -> String {
    let vars = variables(scenario, settings);
    let period_s = 1.0 / scenario.valve.pwm_frequency_hz;
    let mut x = String::new();
    let _ = writeln!(x, r#"<?xml version="1.0" encoding="UTF-8"?>"#);
    let _ = writeln!(
        x,
        r#"<fmiModelDescription fmiVersion="{FMI_VERSION}" modelName="{}" instantiationToken="{}" description="{}" generationTool="vlm {}" variableNamingConvention="structured">"#,
        escape(&format!("vlm thrusters: {}", scenario.name)),
        escape(&settings.instantiation_token),
        escape(&format!(
            "vlm's thruster system of scenario '{}' ({} thrusters, {} body): valves, chambers, chips and tank; inputs at the {:?} level; a step is a whole number of PWM periods of {period_s} s",
            scenario.name,
            scenario.thrusters.len(),
            if scenario.body == vlm_core::scenario::BodyModel::Rigid { "vlm's rigid" } else { "an external" },
            settings.input,
        )),
        env!("CARGO_PKG_VERSION"),
    );
    let _ = writeln!(
        x,
        r#"  <CoSimulation modelIdentifier="{MODEL_IDENTIFIER}" canHandleVariableCommunicationStepSize="true" fixedInternalStepSize="{}" canGetAndSetFMUState="true" canSerializeFMUState="false" canReturnEarlyAfterIntermediateUpdate="false" providesIntermediateUpdate="false" hasEventMode="false"/>"#,
        number(period_s)
    );
    x.push_str("  <UnitDefinitions>\n");
    for (name, e, factor) in UNITS {
        let names = ["kg", "m", "s", "A", "K", "rad"];
        let mut attrs = String::new();
        for (n, v) in names.iter().zip(e) {
            if *v != 0 {
                let _ = write!(attrs, r#" {n}="{v}""#);
            }
        }
        if *factor != 1.0 {
            let _ = write!(attrs, r#" factor="{}""#, number(*factor));
        }
        let _ = writeln!(x, r#"    <Unit name="{}"><BaseUnit{attrs}/></Unit>"#, escape(name));
    }
    x.push_str("  </UnitDefinitions>\n");
    x.push_str("  <LogCategories>\n    <Category name=\"logStatusError\" description=\"Errors: bad values, bad calls, numerical failures\"/>\n    <Category name=\"logEvents\" description=\"Commands taking effect\"/>\n  </LogCategories>\n");
    let _ = writeln!(
        x,
        r#"  <DefaultExperiment startTime="0.0" stopTime="{}" stepSize="{}"/>"#,
        number(scenario.duration_s),
        number(period_s)
    );
    x.push_str("  <ModelVariables>\n");
    for v in &vars {
        let mut attrs = format!(
            r#"name="{}" valueReference="{}" causality="{}""#,
            escape(&v.name),
            v.value_reference,
            v.causality.name()
        );
        let variability = match v.causality {
            Causality::Parameter => "fixed",
            Causality::Input => "discrete",
            Causality::Independent | Causality::Output => "continuous",
        };
        let _ = write!(attrs, r#" variability="{variability}""#);
        let _ = write!(attrs, r#" description="{}""#, escape(&v.description));
        if v.unit != "1" {
            let _ = write!(attrs, r#" unit="{}""#, escape(v.unit));
        }
        if let Some(min) = v.min {
            let _ = write!(attrs, r#" min="{}""#, number(min));
        }
        if let Some(max) = v.max {
            let _ = write!(attrs, r#" max="{}""#, number(max));
        }
        if let Some(start) = v.start {
            let _ = write!(attrs, r#" start="{}""#, number(start));
        }
        let _ = writeln!(x, "    <Float64 {attrs}/>");
    }
    x.push_str("  </ModelVariables>\n  <ModelStructure>\n");
    for v in vars.iter().filter(|v| v.causality == Causality::Output) {
        let _ = writeln!(x, r#"    <Output valueReference="{}"/>"#, v.value_reference);
    }
    for v in vars.iter().filter(|v| v.causality == Causality::Output) {
        let _ = writeln!(x, r#"    <InitialUnknown valueReference="{}"/>"#, v.value_reference);
    }
    x.push_str("  </ModelStructure>\n</fmiModelDescription>\n");
    x
}
