//! Presets: the shipped cello D equals the engine defaults; malformed files are refused with the
//! file, the field and the reason.

use rosin::preset::{Preset, SCHEMA_VERSION};
use rosin::VoiceConfig;
use std::path::Path;

fn presets_dir() -> &'static Path {
    Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/presets"))
}

#[test]
fn shipped_presets_load_and_the_cello_d_is_the_default() {
    let mut count = 0;
    for entry in std::fs::read_dir(presets_dir()).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "toml") {
            let p = Preset::load(&path).unwrap_or_else(|e| panic!("{e}"));
            assert_eq!(p.schema_version, SCHEMA_VERSION);
            rosin::Voice::new(&p.voice_config(), 48_000.0).unwrap();
            count += 1;
        }
    }
    assert!(count >= 1);
    let cello = Preset::load(&presets_dir().join("cello-d.toml")).unwrap();
    let d = VoiceConfig::default();
    assert_eq!(cello.string, d.string);
    assert_eq!(cello.bow.curve, d.curve);
    assert_eq!(cello.bow.contact, d.contact);
}

#[test]
fn round_trip_through_toml() {
    let p = Preset::default();
    let text = p.to_toml_string();
    assert_eq!(
        Preset::from_toml_str(&text, Path::new("x.toml")).unwrap(),
        p
    );
}

fn error_of(text: &str) -> String {
    Preset::from_toml_str(text, Path::new("presets/bad.toml"))
        .unwrap_err()
        .to_string()
}

#[test]
fn malformed_presets_name_file_field_and_reason() {
    let e = error_of("schema_version = 1\nname = \"x\"\n[string]\nimpedance_kg_per_s = -0.5\n");
    assert!(
        e.contains("presets/bad.toml")
            && e.contains("string.impedance_kg_per_s")
            && e.contains("-0.5"),
        "{e}"
    );

    let e = error_of("schema_version = 1\nname = \"x\"\n[string]\nq_transverse = nan\n");
    assert!(
        e.contains("string.q_transverse") && e.contains("finite"),
        "{e}"
    );

    let e = error_of("schema_version = 1\nname = \"x\"\n[string]\nf0_hz = \"high\"\n");
    assert!(
        e.contains("presets/bad.toml") && e.contains("line 4"),
        "{e}"
    );

    let e = error_of("schema_version = 1\nname = \"x\"\n[string]\nlenght_m = 0.7\n");
    assert!(e.contains("lenght_m"), "{e}");

    let e = error_of("schema_version = 7\nname = \"x\"\n");
    assert!(e.contains("schema_version") && e.contains('7'), "{e}");

    let e = error_of("name = \"x\"\n");
    assert!(e.contains("schema_version"), "{e}");

    let e =
        error_of("schema_version = 1\nname = \"x\"\n[bow.contact]\ncontact_radius_at_1n_m = 0.5\n");
    assert!(e.contains("bow.contact.contact_radius_at_1n_m"), "{e}");

    let e = error_of("this is not toml");
    assert!(e.contains("presets/bad.toml"), "{e}");

    let e = Preset::load(Path::new("/nonexistent/x.toml"))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("/nonexistent/x.toml") && e.contains("cannot read"),
        "{e}"
    );
}

/// Every shipped string, bowed from rest as in the paper's runs (thermal model, 0.05 m/s,
/// β 0.11) with the cello D's 0.3 N scaled by its impedance (Schelleng's force limits scale with
/// Z0), settles into Helmholtz motion: one slip per period at its own pitch. The violin strings'
/// torsion is estimated ([E] in their files), so this is the check that their data make a
/// playable string.
#[test]
fn every_shipped_string_gives_helmholtz_motion_at_a_scaled_bow_force() {
    use rosin::classify::Regime;
    use rosin::research::{run, RunSpec};
    let cello_d = Preset::load(&presets_dir().join("cello-d.toml")).unwrap();
    let z_ref = cello_d.string.impedance_kg_per_s;
    for entry in std::fs::read_dir(presets_dir()).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_none_or(|e| e != "toml") {
            continue;
        }
        let p = Preset::load(&path).unwrap();
        let force_n = 0.3 * p.string.impedance_kg_per_s / z_ref;
        let spec = RunSpec::paper(rosin::FrictionModel::Thermal, 0.11, force_n);
        let out = run(&p.voice_config(), &spec, false).unwrap();
        let c = &out.classification;
        eprintln!("{}: {force_n:.3} N -> {c:?}", path.display());
        assert_eq!(c.regime, Regime::Helmholtz, "{}: {c:?}", path.display());
        assert_eq!(c.slips_per_period, 1, "{}", path.display());
    }
}
