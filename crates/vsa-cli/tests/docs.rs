//! The documentation's configuration blocks against the code: `docs/damp.md`'s *Defaults*
//! block is what `vsa damp --print-config` prints, and its example loads and runs.

mod common;
use common::run;

/// The first ```toml block after `heading` in `docs/damp.md`.
fn toml_block(heading: &str) -> String {
    toml_block_in("damp.md", heading)
}

/// The first ```toml block after `heading` in `docs/<doc>`.
fn toml_block_in(doc: &str, heading: &str) -> String {
    let path = format!("{}/../../docs/{doc}", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
    let at = text
        .find(heading)
        .unwrap_or_else(|| panic!("no {heading:?}"));
    let rest = &text[at..];
    let start = rest.find("```toml\n").expect("a toml block") + "```toml\n".len();
    let end = rest[start..].find("```").expect("closed") + start;
    rest[start..end].to_owned()
}

#[test]
fn the_documented_defaults_are_what_print_config_prints() {
    let documented: toml::Table = toml_block("### Defaults").parse().expect("valid TOML");
    let o = run(&["damp", "--print-config"]);
    assert!(o.status.success());
    let printed: toml::Table = String::from_utf8(o.stdout)
        .expect("utf8")
        .parse()
        .expect("TOML");
    assert_eq!(documented, printed);
}

#[test]
fn the_documented_example_loads_and_differs_from_the_defaults() {
    let dir = tempfile::tempdir().expect("tmp");
    let file = dir.path().join("example.toml");
    std::fs::write(&file, toml_block("### An example")).expect("write");
    let o = run(&[
        "damp",
        "--config",
        file.to_str().expect("utf8"),
        "--print-config",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let printed: toml::Table = String::from_utf8(o.stdout)
        .expect("utf8")
        .parse()
        .expect("TOML");
    assert_eq!(printed["law"].as_str(), Some("anticipated"));
    assert_eq!(printed["plant"]["counts_per_turn"].as_integer(), Some(4096));
    assert_eq!(
        printed["anticipated"]["horizon_secs"].as_float(),
        Some(0.06)
    );
}

#[test]
fn docs_kick_defaults_are_what_print_config_prints() {
    let documented: toml::Table = toml_block_in("kick.md", "### Defaults")
        .parse()
        .expect("valid TOML");
    let o = run(&["kick", "--print-config"]);
    assert!(o.status.success());
    let printed: toml::Table = String::from_utf8(o.stdout)
        .expect("utf8")
        .parse()
        .expect("TOML");
    assert_eq!(documented, printed);
}

#[test]
fn docs_energy_defaults_are_what_print_config_prints() {
    let documented: toml::Table = toml_block_in("energy.md", "### Defaults")
        .parse()
        .expect("valid TOML");
    let o = run(&["energy", "--print-config"]);
    assert!(o.status.success());
    let printed: toml::Table = String::from_utf8(o.stdout)
        .expect("utf8")
        .parse()
        .expect("TOML");
    assert_eq!(documented, printed);
}

#[test]
fn docs_throw_defaults_are_what_print_config_prints() {
    let documented: toml::Table = toml_block_in("throw-cli.md", "### Defaults")
        .parse()
        .expect("valid TOML");
    let o = run(&["throw", "--print-config"]);
    assert!(o.status.success());
    let printed: toml::Table = String::from_utf8(o.stdout)
        .expect("utf8")
        .parse()
        .expect("TOML");
    assert_eq!(documented, printed);
}
